//! Noise generators with known Allan variance (docs/algorithms.md section 5), seeded and
//! reproducible whatever the number of threads: samples come in blocks of 2^16, and block b
//! draws from its own stream seeded by SplitMix64 of (seed, b).
//!
//! | generator | output (rate samples at interval tau0) | AVAR |
//! |---|---|---|
//! | [`white`] | N(0, s^2) | s^2 tau0 / tau (white rate: s = N / sqrt(tau0)) |
//! | [`random_walk`] | cumulative sum of N(0, s^2) steps (s = K sqrt(tau0)) | K^2 tau / 3 |
//! | [`flicker`] | Kasdin-Walter (1992) fractional integration of order 1/2 of N(0, s^2) | (2 ln 2 / pi) B^2 with s = B |
//! | [`markov`] | first-order Gauss-Markov, correlation time Tc, stationary std s | hump at tau = 1.89 Tc |
//!
//! Kasdin-Walter: the filter `h_0 = 1`, `h_k = h_{k-1} (k - 1 + a/2) / k` with `a = 1` turns white
//! noise of variance `s^2` into a sequence whose one-sided spectrum tends to `s^2 / (pi f)` at low
//! frequency, i.e. flicker rate noise with `h_-1 = s^2 / pi`; it is applied as a linear
//! convolution through a real FFT of twice the length.

use rayon::prelude::*;

const BLOCK: usize = 1 << 16;

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// xoshiro256++ (Blackman and Vigna).
struct Xoshiro([u64; 4]);

impl Xoshiro {
    fn new(seed: u64, stream: u64) -> Self {
        let mut z = splitmix(seed ^ splitmix(stream.wrapping_add(0x1234_5678)));
        let mut s = [0u64; 4];
        for v in &mut s {
            z = splitmix(z);
            *v = z;
        }
        Xoshiro(s)
    }

    #[inline]
    fn next(&mut self) -> u64 {
        let s = &mut self.0;
        let r = (s[0].wrapping_add(s[3])).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        r
    }

    /// Uniform in (0, 1).
    #[inline]
    fn uniform(&mut self) -> f64 {
        ((self.next() >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
    }
}

/// `n` independent N(0, std^2) samples.
pub fn white(n: usize, std: f64, seed: u64) -> Vec<f64> {
    let mut out = vec![0.0; n];
    out.par_chunks_mut(BLOCK).enumerate().for_each(|(b, chunk)| {
        let mut rng = Xoshiro::new(seed, b as u64);
        let mut i = 0;
        while i < chunk.len() {
            // Box-Muller: two normals per pair of uniforms
            let (u1, u2) = (rng.uniform(), rng.uniform());
            let r = (-2.0 * u1.ln()).sqrt() * std;
            let (s, c) = (2.0 * std::f64::consts::PI * u2).sin_cos();
            chunk[i] = r * c;
            if i + 1 < chunk.len() {
                chunk[i + 1] = r * s;
            }
            i += 2;
        }
    });
    out
}

/// Random walk: cumulative sum of `n` N(0, step_std^2) steps.
pub fn random_walk(n: usize, step_std: f64, seed: u64) -> Vec<f64> {
    let mut w = white(n, step_std, seed);
    let mut acc = 0.0;
    for v in &mut w {
        acc += *v;
        *v = acc;
    }
    w
}

/// Flicker noise by Kasdin-Walter fractional integration of white noise of std `std`.
pub fn flicker(n: usize, std: f64, seed: u64) -> Vec<f64> {
    if n == 0 {
        return vec![];
    }
    let w = white(n, std, seed);
    let mut h = vec![0.0; n];
    h[0] = 1.0;
    for k in 1..n {
        h[k] = h[k - 1] * (k as f64 - 0.5) / k as f64;
    }
    let len = 2 * n;
    let mut planner = realfft::RealFftPlanner::<f64>::new();
    let fwd = planner.plan_fft_forward(len);
    let inv = planner.plan_fft_inverse(len);
    let mut a = w;
    a.resize(len, 0.0);
    let mut b = h;
    b.resize(len, 0.0);
    let mut sa = fwd.make_output_vec();
    let mut sb = fwd.make_output_vec();
    fwd.process(&mut a, &mut sa).expect("buffer sizes match the plan");
    fwd.process(&mut b, &mut sb).expect("buffer sizes match the plan");
    for (x, y) in sa.iter_mut().zip(&sb) {
        *x *= *y;
    }
    drop(sb);
    inv.process(&mut sa, &mut a).expect("buffer sizes match the plan");
    a.truncate(n);
    let scale = 1.0 / len as f64;
    a.iter_mut().for_each(|v| *v *= scale);
    a
}

/// First-order Gauss-Markov process sampled every `tau0` s: `x_k = phi x_{k-1} + e_k` with
/// `phi = exp(-tau0/tc)` and `e ~ N(0, std^2 (1 - phi^2))`, started in its stationary law.
pub fn markov(n: usize, std: f64, tc: f64, tau0: f64, seed: u64) -> Vec<f64> {
    let phi = (-tau0 / tc).exp();
    let mut e = white(n, std * (1.0 - phi * phi).sqrt(), seed);
    let mut x = white(1, std, seed ^ 0xA5A5_A5A5).first().copied().unwrap_or(0.0);
    for v in &mut e {
        x = phi * x + *v;
        *v = x;
    }
    e
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reproducible_and_normal() {
        let a = white(200_001, 2.0, 7);
        let b = white(200_001, 2.0, 7);
        assert_eq!(a, b);
        assert_ne!(a, white(200_001, 2.0, 8));
        let mean = a.iter().sum::<f64>() / a.len() as f64;
        let var = a.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / a.len() as f64;
        assert!(mean.abs() < 0.02 && (var / 4.0 - 1.0).abs() < 0.01);
    }

    #[test]
    fn flicker_filter_matches_direct_convolution() {
        let n = 300;
        let f = flicker(n, 1.0, 3);
        let w = white(n, 1.0, 3);
        let mut h = vec![1.0; n];
        for k in 1..n {
            h[k] = h[k - 1] * (k as f64 - 0.5) / k as f64;
        }
        for i in [0usize, 1, 10, 299] {
            let direct: f64 = (0..=i).map(|k| h[k] * w[i - k]).sum();
            assert!((f[i] - direct).abs() < 1e-10, "{i}");
        }
    }
}
