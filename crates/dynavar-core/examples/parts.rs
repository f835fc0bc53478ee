//! Timing of the parts of the octave static path at N = 1e7 (profiling aid): best of 5.
use dynavar_core::{compute_data, pyramid, DataType, Estimator, TauSpec};
use std::time::Instant;

mod common;

fn best<R: Default>(what: &str, mut f: impl FnMut() -> R) -> R {
    if let Some(only) = std::env::args().nth(1) {
        if !what.contains(only.as_str()) {
            return R::default();
        }
    }
    let mut t_best = f64::INFINITY;
    let mut r = None;
    for _ in 0..5 {
        let t = Instant::now();
        r = Some(f());
        t_best = t_best.min(t.elapsed().as_secs_f64());
    }
    println!("{what:<14} {:8.1} ms", t_best * 1e3);
    r.expect("ran")
}

fn main() {
    let n = 10_000_000;
    let y = common::uniform(n);
    best("scan", || dynavar_core::series::scan(&y).unwrap());
    let mean = dynavar_core::series::finite_mean(&y);
    best("mean", || dynavar_core::series::finite_mean(&y));
    let small: Vec<usize> = (0..=14).map(|j| 1usize << j).collect();
    let large: Vec<usize> = (15..=22).map(|j| 1usize << j).collect();
    best("oadev m=1", || pyramid::sums(&y, mean, Estimator::Oadev, &[1]).map(|v| v.len()).unwrap_or(0));
    best("oadev m<=16", || pyramid::sums(&y, mean, Estimator::Oadev, &[1, 2, 4, 8, 16]).map(|v| v.len()).unwrap_or(0));
    for est in [Estimator::Oadev, Estimator::Mdev] {
        best(&format!("{} small", est.name()), || pyramid::sums(&y, mean, est, &small).map(|v| v.len()).unwrap_or(0));
        best(&format!("{} large", est.name()), || pyramid::sums(&y, mean, est, &large).map(|v| v.len()).unwrap_or(0));
    }
    best("edges", || {
        let all: Vec<usize> = small.iter().chain(&large).copied().collect();
        pyramid::total_edges_all(&y, mean, &all, None).iter().map(|s| s.sum).sum::<f64>()
    });
    for est in [Estimator::Oadev, Estimator::Mdev, Estimator::Totdev] {
        best(&format!("{} total", est.name()), || compute_data(&y, 1.0, DataType::Rate, est, &TauSpec::Octave).map(|o| o.devs.len()).unwrap_or(0));
    }
}
