//! Timing of the dynamic engine's pieces (profiling aid): best of 5 runs each.
//! `dyntiming davar` stops after the DAVAR case.
use dynavar_core::dynamic::{evaluate, evaluate_data};
use dynavar_core::schedule::{adaptive, fixed, Adaptive};
use dynavar_core::{DataType, Estimator, Series};

mod common;
use common::best;

fn main() {
    let n = 1_000_000;
    let y = common::uniform(n);
    let series = best("prepare", || Series::new(&y, 1.0, DataType::Rate).unwrap());
    let sch = best("fixed schedule + kurtosis", || fixed(&y, 0, 10_000, 10).unwrap());
    let ms: Vec<usize> = (0..12).map(|k| 1usize << k).collect();
    best("davar evaluate", || evaluate(&series, Estimator::Oadev, &ms, &sch.windows, dynavar_core::Control::none()).unwrap());
    // what the Python call runs: points made tile by tile from the rates, no series
    best("davar from the data", || evaluate_data(&y, 1.0, DataType::Rate, Estimator::Oadev, &ms, &sch.windows, dynavar_core::Control::none()).unwrap());
    if std::env::args().nth(1).as_deref() == Some("davar") {
        return;
    }
    let p = Adaptive { min_window: 4096, max_window: 32768, window_step: 2.0 * 256.0 * (32768.0 - 4096.0) / 4096.0, threshold: 3.1, initial_window: 32768, hop: 256 };
    let sch = best("adaptive schedule", || adaptive(&y, 0, &p).unwrap());
    let ms: Vec<usize> = (0..14).map(|k| 1usize << k).collect();
    best("kdtvar evaluate", || evaluate(&series, Estimator::Totdev, &ms, &sch.windows, dynavar_core::Control::none()).unwrap());
}
