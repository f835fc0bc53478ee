//! Shared by the profiling examples: a deterministic uniform record and a best-of-five timer.
#![allow(dead_code)] // each example uses what it needs

use std::time::Instant;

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

/// Runs `f` five times, prints the best time under `what` and returns the last result.
pub fn best<R>(what: &str, mut f: impl FnMut() -> R) -> R {
    let mut t_best = f64::INFINITY;
    let mut r = None;
    for _ in 0..5 {
        let t = Instant::now();
        r = Some(f());
        t_best = t_best.min(t.elapsed().as_secs_f64());
    }
    println!("{what:<28} {:8.1} ms", t_best * 1e3);
    r.expect("ran")
}
