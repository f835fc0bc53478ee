//! Rough timing of the dynamic engine's pieces (profiling aid).
use dynavar_core::dynamic::evaluate;
use dynavar_core::schedule::{adaptive, fixed, Adaptive};
use dynavar_core::{DataType, Estimator, Series};
use std::time::Instant;

mod common;

fn main() {
    let n = 1_000_000;
    let y = common::uniform(n);
    let t = Instant::now();
    let series = Series::new(&y, 1.0, DataType::Rate).unwrap();
    println!("prepare {:?}", t.elapsed());
    let t = Instant::now();
    let sch = fixed(&y, 0, 10_000, 10).unwrap();
    println!("fixed schedule + kurtosis {:?} ({} windows)", t.elapsed(), sch.windows.len());
    let ms: Vec<usize> = (0..12).map(|k| 1usize << k).collect();
    let t = Instant::now();
    evaluate(&series, Estimator::Oadev, &ms, &sch.windows, &|_, _| true).unwrap();
    println!("davar evaluate {:?}", t.elapsed());
    let p = Adaptive { min_window: 4096, max_window: 32768, window_step: 2.0 * 256.0 * (32768.0 - 4096.0) / 4096.0, threshold: 3.1, initial_window: 32768, hop: 256 };
    let t = Instant::now();
    let sch = adaptive(&y, 0, &p).unwrap();
    println!("adaptive schedule {:?} ({} windows)", t.elapsed(), sch.windows.len());
    let ms: Vec<usize> = (0..14).map(|k| 1usize << k).collect();
    let t = Instant::now();
    evaluate(&series, Estimator::Totdev, &ms, &sch.windows, &|_, _| true).unwrap();
    println!("kdtvar evaluate {:?}", t.elapsed());
}
