//! Timing of the block-sum path per factor (profiling aid).
use dynavar_core::{compute_data, octave, DataType, Estimator, TauSpec};
use std::time::Instant;

mod common;

fn main() {
    let n = 10_000_000;
    let y = common::uniform(n);
    let mean = 0.5;
    let small: Vec<usize> = (0..=14).map(|j| 1usize << j).collect();
    let t = Instant::now();
    octave::sums(&y, mean, Estimator::Oadev, &small).expect("finite");
    println!("small levels (15) {:?}", t.elapsed());
    for j in [15, 18, 21] {
        let t = Instant::now();
        octave::sums(&y, mean, Estimator::Oadev, &[1 << j]).expect("finite");
        println!("level 2^{j} {:?}", t.elapsed());
    }
    for est in [Estimator::Oadev, Estimator::Mdev, Estimator::Totdev] {
        let t = Instant::now();
        compute_data(&y, 1.0, DataType::Rate, est, &TauSpec::Octave, dynavar_core::Control::none()).unwrap();
        println!("{} total {:?}", est.name(), t.elapsed());
    }
}
