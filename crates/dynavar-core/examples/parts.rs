//! Timing of the parts of the octave static path at N = 1e7 (profiling aid): best of 5.
//! `parts NAME` times only the parts whose name contains NAME.
use dynavar_core::{compute_data, octave, DataType, Estimator, TauSpec};

mod common;

/// [`common::best`], skipped (returning the default) unless its name contains the first
/// command-line argument, when there is one.
fn best<R: Default>(what: &str, f: impl FnMut() -> R) -> R {
    match std::env::args().nth(1) {
        Some(only) if !what.contains(only.as_str()) => R::default(),
        _ => common::best(what, f),
    }
}

fn main() {
    let n = 10_000_000;
    let y = common::uniform(n);
    let mean = best("scan and mean", || dynavar_core::series::scan_mean(&y).map(|s| s.mean).unwrap_or(0.0));
    let small: Vec<usize> = (0..=13).map(|j| 1usize << j).collect();
    let large: Vec<usize> = (14..=22).map(|j| 1usize << j).collect();
    best("oadev m=1", || octave::sums(&y, mean, Estimator::Oadev, &[1]).map(|v| v.len()).unwrap_or(0));
    best("oadev m<=16", || octave::sums(&y, mean, Estimator::Oadev, &[1, 2, 4, 8, 16]).map(|v| v.len()).unwrap_or(0));
    for est in [Estimator::Oadev, Estimator::Mdev] {
        best(&format!("{} small", est.name()), || octave::sums(&y, mean, est, &small).map(|v| v.len()).unwrap_or(0));
        best(&format!("{} large", est.name()), || octave::sums(&y, mean, est, &large).map(|v| v.len()).unwrap_or(0));
    }
    best("edges", || {
        let all: Vec<usize> = small.iter().chain(&large).copied().collect();
        octave::total_edges_all(&y, mean, &all, None, dynavar_core::Control::none()).iter().map(|s| s.sum).sum::<f64>()
    });
    for est in [Estimator::Oadev, Estimator::Mdev, Estimator::Totdev] {
        best(&format!("{} total", est.name()), || compute_data(&y, 1.0, DataType::Rate, est, &TauSpec::Octave, dynavar_core::Control::none()).map(|o| o.devs.len()).unwrap_or(0));
    }
}
