//! A scene field written as an expression (`exisph::expression`), evaluated at 10⁵ particles:
//! the cost per particle of setting up an initial velocity or pressure from text. Run with
//! `cargo bench --bench expression`.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use exisph::expression::Expression;
use std::hint::black_box;

const PARTICLES: usize = 100_000;

fn bench(c: &mut Criterion) {
    let points: Vec<[f64; 2]> = (0..PARTICLES).map(|k| [(k % 316) as f64 / 316.0, (k / 316) as f64 / 316.0]).collect();
    let mut group = c.benchmark_group("expression_100k_particles");
    group.throughput(Throughput::Elements(PARTICLES as u64));
    for text in ["-100 * x", "5000000 * (1 - x^2 - y^2)", "sin(2 * 3.14159265 * x) * cos(2 * 3.14159265 * y)"] {
        let expression = Expression::parse(text, &["x", "y"]).unwrap();
        group.bench_function(text, |b| {
            b.iter(|| points.iter().map(|x| expression.eval(black_box(x)).unwrap()).sum::<f64>())
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    // No plots, as in the other benches: criterion's plotters backend panics without a font.
    config = Criterion::default().without_plots();
    targets = bench
}
criterion_main!(benches);
