//! Time per large-factor term (m >= 2^14), with the input in cache (3e5 samples) and out of it
//! (1e7): the octave path at the large factors less the same call at m = 1 alone (the tile
//! pass both make). Profiling aid; best of 5.
use dynavar_core::{octave, Estimator};
use std::time::Instant;

mod common;

fn best(reps: usize, mut f: impl FnMut()) -> f64 {
    (0..5)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..reps {
                f();
            }
            t.elapsed().as_secs_f64() / reps as f64
        })
        .fold(f64::MAX, f64::min)
}

fn main() {
    for (n, reps, top) in [(300_000usize, 200, 17u32), (10_000_000, 3, 22)] {
        let y = common::uniform(n);
        let ms: Vec<usize> = (14..=top).map(|j| 1usize << j).collect();
        let terms: usize = ms.iter().map(|&m| n + 1 - 2 * m).sum();
        for est in [Estimator::Oadev, Estimator::Mdev] {
            let ms: Vec<usize> = ms.iter().copied().filter(|&m| m <= est.max_m(n + 1)).collect();
            let with = best(reps, || {
                std::hint::black_box(octave::sums(&y, 0.5, est, &ms));
            });
            let without = best(reps, || {
                std::hint::black_box(octave::sums(&y, 0.5, est, &[1]));
            });
            let t = with - without;
            println!("n={n} {}: large factors {:.2} ms, {:.3} ns/term (wall)", est.name(), t * 1e3, t * 1e9 / terms as f64);
        }
    }
}
