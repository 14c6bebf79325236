//! Criterion benchmark of the transform on the shared workload
//! (`frenet::workload`): forward sweep, inverse sweep, and the brute-force oracle.

#![allow(missing_docs)]

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use frenet::{FrenetPoint, Point2, workload};
use std::hint::black_box;

fn transform(c: &mut Criterion) {
    let w = workload::generate(20_000, 7).expect("workload");
    let n = w.point_count() as u64;
    let frenet: Vec<Vec<(f64, f64)>> = w
        .trajectories
        .iter()
        .map(|t| {
            let f = w.paths[t.path]
                .to_frenet_trajectory(&t.points)
                .expect("forward");
            f.iter().map(|p| (p.s, p.d)).collect()
        })
        .collect();
    let mut group = c.benchmark_group("frenet");
    group.throughput(Throughput::Elements(n));
    let mut out: Vec<FrenetPoint> = Vec::with_capacity(64);
    group.bench_function("forward_sweep", |b| {
        b.iter(|| {
            for t in &w.trajectories {
                out.clear();
                w.paths[t.path]
                    .to_frenet_into(&t.points, &mut out)
                    .expect("forward");
                black_box(&out);
            }
        })
    });
    let mut back: Vec<Point2> = Vec::with_capacity(64);
    group.bench_function("inverse_sweep", |b| {
        b.iter(|| {
            for (t, sd) in w.trajectories.iter().zip(&frenet) {
                back.clear();
                w.paths[t.path]
                    .to_city_into(sd, &mut back)
                    .expect("inverse");
                black_box(&back);
            }
        })
    });
    group.bench_function("brute_force", |b| {
        b.iter(|| {
            for t in &w.trajectories {
                for &p in &t.points {
                    black_box(
                        w.paths[t.path]
                            .to_frenet_brute_force(p)
                            .expect("brute force"),
                    );
                }
            }
        })
    });
    group.finish();
}

criterion_group!(benches, transform);
criterion_main!(benches);
