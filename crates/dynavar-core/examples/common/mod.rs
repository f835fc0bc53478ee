//! Shared by the profiling examples: a deterministic uniform record.

/// `n` uniform samples in [0, 1) from a 64-bit LCG.
pub fn uniform(n: usize) -> Vec<f64> {
    let mut s = 1u64;
    (0..n)
        .map(|_| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        })
        .collect()
}
