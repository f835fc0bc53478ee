//! DAVAR from the data at N = 1e6 (window 10000, hop 10, 12 octave taus), 20 runs: a profiling
//! target for the path the Python call takes.
use dynavar_core::dynamic::evaluate_data;
use dynavar_core::schedule::fixed;
use dynavar_core::{DataType, Estimator};

mod common;

fn main() {
    let y = common::uniform(1_000_000);
    let sch = fixed(&y, 0, 10_000, 10).unwrap();
    let ms: Vec<usize> = (0..12).map(|k| 1usize << k).collect();
    common::best("davar from the data", || {
        for _ in 0..4 {
            std::hint::black_box(evaluate_data(&y, 1.0, DataType::Rate, Estimator::Oadev, &ms, &sch.windows, dynavar_core::Control::none()).unwrap());
        }
    });
}
