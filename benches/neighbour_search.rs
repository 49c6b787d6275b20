//! Cell-linked-list build (binning + list) on jittered lattices, in particles per second.
//!
//! Lattice spacing Δx, support s = 2 · 1.3 Δx (the cubic spline at h/Δx = 1.3), jitter
//! ±0.2 Δx, periodic box, particles first sorted by cell with `cell_order` as the solver
//! does. Each case also times `cell_order` alone (the binning part of a build). Run with
//! `cargo bench --bench neighbour_search`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, SamplingMode, Throughput};
use exisph::lattice::{perturb, regular};
use exisph::neighbours::{NeighbourList, NeighbourSearch};
use exisph::{Domain, Vector};
use std::hint::black_box;
use std::time::Duration;

/// Smoothing length over particle spacing of the cubic spline.
const H_OVER_DX: f64 = 1.3;

/// A jittered lattice of about `n` particles in the unit box, sorted by cell.
fn setup<const D: usize>(n: usize) -> (NeighbourSearch<D>, Vec<Vector<D>>) {
    let per_axis = (n as f64).powf(1.0 / D as f64).round();
    let dx = 1.0 / per_axis;
    let domain = Domain::new(Vector::<D>::zeros(), Vector::<D>::repeat(1.0), [true; D]).unwrap();
    let mut positions = regular(domain.min(), domain.max(), dx);
    perturb(&mut positions, 0.2 * dx, 42, &domain);
    let mut search = NeighbourSearch::new(&domain, 2.0 * H_OVER_DX * dx).unwrap();
    let order = search.cell_order(&positions).unwrap();
    let positions = order.iter().map(|&k| positions[k as usize]).collect();
    (search, positions)
}

fn bench_case<const D: usize>(c: &mut Criterion, n: usize) {
    let (mut search, positions) = setup::<D>(n);
    let large = n >= 100_000;
    let huge = n >= 1_000_000;
    let n = positions.len();
    let mut list = NeighbourList::new();
    search.build(&positions, n, &mut list).unwrap();
    println!("{D}D, {n} particles: {:?} cells, mean neighbour count {:.2}", search.cells_per_axis(), list.mean_count());

    let mut group = c.benchmark_group(format!("neighbour_build_{D}d"));
    group.throughput(Throughput::Elements(n as u64));
    if large {
        group.sampling_mode(SamplingMode::Flat);
        group.sample_size(10);
        group.warm_up_time(Duration::from_secs(1));
        group.measurement_time(Duration::from_secs(if huge { 8 } else { 4 }));
    } else {
        group.sample_size(20);
        group.warm_up_time(Duration::from_secs(1));
        group.measurement_time(Duration::from_secs(3));
    }
    group.bench_with_input(BenchmarkId::new("build", n), &positions, |b, positions| {
        b.iter(|| {
            search.build(black_box(positions), positions.len(), &mut list).unwrap();
            black_box(list.pair_count())
        })
    });
    // The binning alone (plus the copy of the permutation), which `build` includes.
    group.bench_with_input(BenchmarkId::new("cell_order", n), &positions, |b, positions| {
        b.iter(|| black_box(search.cell_order(black_box(positions)).unwrap()))
    });
    group.finish();
}

fn neighbour_build(c: &mut Criterion) {
    bench_case::<2>(c, 10_000);
    bench_case::<2>(c, 100_000);
    bench_case::<2>(c, 1_000_000);
    bench_case::<3>(c, 100_000);
}

criterion_group! {
    name = benches;
    // No plots: with the workspace's `plotters` features (ab_glyph, no system fonts) the
    // plotters backend of criterion cannot draw its captions and panics.
    config = Criterion::default().without_plots();
    targets = neighbour_build
}
criterion_main!(benches);
