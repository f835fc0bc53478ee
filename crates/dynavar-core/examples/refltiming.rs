//! Time per mirror-image TOTVAR term (profiling aid).
use dynavar_core::kernels::{total_reflected_fast, Points};
use dynavar_core::{DataType, Series};
use std::time::Instant;

mod common;

fn main() {
    let y = common::uniform(40_000);
    let s = Series::new(&y, 1.0, DataType::Rate).unwrap();
    let x = Points { hi: &s.hi, lo: &s.lo };
    let reps = 2000;
    let z = dynavar_core::kernels::rates(x);
    for m in [64usize, 1024, 8192] {
        let t = Instant::now();
        let mut acc = 0.0;
        for r in 0..reps {
            acc += total_reflected_fast(x, Some(&z), &s.gaps, r % 64, 32768, m).sum;
        }
        let dt = t.elapsed().as_secs_f64();
        println!("m={m}: {:.2} ns/term ({acc:.3e})", dt * 1e9 / (reps as f64 * 2.0 * (m - 1) as f64));
    }
    for len in [1024usize, 16384] {
        let w: Vec<f64> = common::uniform(len);
        let reps = 20_000_000 / len;
        let t = Instant::now();
        let mut acc = 0.0;
        for r in 0..reps {
            acc += dynavar_core::running::running_sum_sq(dynavar_core::dd::Dd { hi: r as f64, lo: 0.0 }, &w);
        }
        let dt = t.elapsed().as_secs_f64();
        println!("running_sum_sq len={len}: {:.3} ns/value ({acc:.3e})", dt * 1e9 / (reps * len) as f64);
    }
}
