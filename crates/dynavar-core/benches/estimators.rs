use criterion::{criterion_group, criterion_main, Criterion};
use dynavar_core::{compute, DataType, Estimator, Series, TauSpec};

fn data(n: usize) -> Vec<f64> {
    let mut s = 12345u64;
    (0..n)
        .map(|_| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let y = data(1_000_000);
    let s = Series::new(&y, 1.0, DataType::Rate).unwrap();
    for est in [Estimator::Oadev, Estimator::Mdev, Estimator::Totdev] {
        c.bench_function(&format!("{}_1e6_octave", est.name()), |b| {
            b.iter(|| compute(&s, est, &TauSpec::Octave).unwrap())
        });
    }
    c.bench_function("prepare_1e6", |b| b.iter(|| Series::new(&y, 1.0, DataType::Rate).unwrap()));
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench
}
criterion_main!(benches);
