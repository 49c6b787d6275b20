//! The closest point of a triangle mesh (`exisph::geometry::surface`), as a body asks it of
//! every particle near it each step: icospheres of 1,280, 5,120 and 20,480 triangles, the
//! queries at 10⁴ points in a shell from 0.9 to 1.1 radii. The grid of facets keeps the cost
//! per query nearly flat in the number of triangles. Run with `cargo bench --bench surface`.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use exisph::geometry::surface::Surface;
use nalgebra::Vector3;
use std::hint::black_box;

const QUERIES: usize = 10_000;

fn bench(c: &mut Criterion) {
    // Points on a spiral through the shell, deterministic.
    let points: Vec<Vector3<f64>> = (0..QUERIES)
        .map(|k| {
            let t = k as f64 / QUERIES as f64;
            let (z, angle) = (1.0 - 2.0 * t, k as f64 * 2.399_963);
            let ring = (1.0 - z * z).sqrt();
            Vector3::new(ring * angle.cos(), ring * angle.sin(), z) * (0.9 + 0.2 * ((k * 7919) % 1000) as f64 / 1000.0)
        })
        .collect();
    let mut group = c.benchmark_group("mesh_closest_point_10k_queries");
    group.throughput(Throughput::Elements(QUERIES as u64));
    for levels in [3, 4, 5] {
        let sphere = Surface::icosphere(&Vector3::zeros(), 1.0, levels);
        let label = format!("{} triangles", sphere.facets().len());
        group.bench_function(&label, |b| {
            b.iter(|| {
                points.iter().filter_map(|x| sphere.closest(black_box(x), false)).map(|c| c.distance).sum::<f64>()
            })
        });
        group.bench_function(format!("{label}, inside"), |b| {
            b.iter(|| points.iter().filter(|x| sphere.contains(black_box(x))).count())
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
