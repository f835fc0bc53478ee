//! Rough timing of the pieces at N = 1e7 (for profiling; the benchmarks are in benches/ and
//! benchmarks/).
use dynavar_core::{estimator::Prepared, DataType, Estimator, Series, TauSpec};
use std::time::Instant;

mod common;

fn main() {
    let n: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(10_000_000);
    let y = common::uniform(n);
    let t = Instant::now();
    let series = Series::new(&y, 1.0, DataType::Rate).unwrap();
    println!("prepare {:?}", t.elapsed());
    let t = Instant::now();
    let prep = Prepared::new(&series, true).unwrap();
    println!("prefix {:?}", t.elapsed());
    for est in [Estimator::Oadev, Estimator::Mdev, Estimator::Totdev] {
        let ms = TauSpec::Octave.factors(1.0, est.max_m(series.len()));
        let t = Instant::now();
        for &m in &ms {
            let t1 = Instant::now();
            let _ = prep.sum(est, m);
            if m == 1 || m == 1024 || m >= 1 << 20 {
                println!("  {} m={m} {:?}", est.name(), t1.elapsed());
            }
        }
        println!("{} {} taus {:?}", est.name(), ms.len(), t.elapsed());
    }
}
