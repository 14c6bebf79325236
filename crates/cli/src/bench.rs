//! `frenetshift bench ...`: performance figures measured in one run, each against
//! a baseline measured in the same run.

use std::hint::black_box;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use frenet::{FrenetPoint, Point2, Status, workload};
use serde::Serialize;

/// What to benchmark.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// The Cartesian ↔ Frenét transform on Argoverse-like centerlines (one thread).
    Frenet(FrenetBenchArgs),
    /// Argoverse 1 CSV reading: generated ~90 KB scenario files, read from disk in
    /// parallel, against plain file reading and single-thread parsing in the same run.
    Av1(crate::bench_av1::Av1BenchArgs),
    /// Frenét+ preprocessing (candidates + selection + normalization) on scenes with maps.
    Prep(crate::prep_cmd::PrepBenchArgs),
    /// Features + PCA + K-Means of the shift split on many scenarios in memory.
    Split(crate::split_cmd::SplitBenchArgs),
    /// NN+map exact search: query time against a large training set.
    Nn(NnBenchArgs),
}

/// Arguments of `frenetshift bench nn`.
#[derive(Debug, Args)]
pub struct NnBenchArgs {
    /// Training samples (20 observed steps each).
    #[arg(long, default_value_t = 150_000)]
    train: usize,
    /// Queries.
    #[arg(long, default_value_t = 2000)]
    queries: usize,
}

fn bench_nn(args: &NnBenchArgs) {
    use common::SplitMix64;
    let mut rng = SplitMix64::new(1);
    let (obs, pred) = (20, 30);
    let mut set = models::data::TrajectorySet {
        obs,
        pred,
        histories: Vec::with_capacity(args.train * obs * 2),
        futures: vec![0.0; args.train * pred * 2],
        ids: (0..args.train).map(|i| i.to_string()).collect(),
    };
    for _ in 0..args.train * obs * 2 {
        set.histories.push(rng.uniform(-30.0, 30.0) as f32);
    }
    let nn = models::nn::NearestNeighbours::new(set);
    let queries: Vec<Vec<f32>> = (0..args.queries.max(1))
        .map(|_| {
            (0..obs * 2)
                .map(|_| rng.uniform(-30.0, 30.0) as f32)
                .collect()
        })
        .collect();
    let t = Instant::now();
    let mut checksum = 0usize;
    for q in &queries {
        checksum += nn.query(q, 6).first().map_or(0, |x| x.0);
    }
    let secs = t.elapsed().as_secs_f64();
    black_box(checksum);
    println!(
        "NN+map exact search over {} training samples: {:.2} ms per query ({:.0} queries/s, {} threads)",
        args.train,
        1000.0 * secs / queries.len() as f64,
        queries.len() as f64 / secs,
        rayon::current_num_threads()
    );
}

/// Arguments of `frenetshift bench frenet`.
#[derive(Debug, Args)]
pub struct FrenetBenchArgs {
    /// Number of trajectory points in the workload (50-point trajectories).
    #[arg(long, default_value_t = 1_000_000)]
    points: usize,
    /// Seed of the workload generator.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Timed repetitions; the fastest is reported.
    #[arg(long, default_value_t = 3)]
    repeats: usize,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

/// The figures of one `bench frenet` run.
#[derive(Debug, Serialize)]
pub struct FrenetBenchReport {
    /// Trajectory points in the workload.
    pub points: usize,
    /// Reference paths in the workload.
    pub paths: usize,
    /// Seed of the workload.
    pub seed: u64,
    /// City → Frenét with the monotone sweep, points per second, one thread.
    pub forward_pts_per_s: f64,
    /// Frenét → city with the walking segment search, points per second.
    pub inverse_pts_per_s: f64,
    /// City → Frenét by evaluating every segment (the test oracle), points per second.
    pub brute_force_pts_per_s: f64,
    /// `forward_pts_per_s / brute_force_pts_per_s`.
    pub forward_speedup_vs_brute_force: f64,
    /// `ReferencePath::new` on the workload's centerlines, paths per second.
    pub path_construction_per_s: f64,
    /// Mean city → Frenét → city error over all points, metres.
    pub roundtrip_mean_m: f64,
    /// Largest city → Frenét → city error, metres.
    pub roundtrip_max_m: f64,
    /// Non-finite values among all outputs (s, d, x, y).
    pub nan_count: usize,
    /// Points whose status is `Ambiguous`.
    pub ambiguous_count: usize,
    /// Points whose sweep result differed from the brute force (must be 0).
    pub sweep_mismatch_count: usize,
    /// Mean |s − s_orthogonal| over interior points, metres: how far the
    /// interpolated-normal model's s is from plain orthogonal projection.
    pub s_vs_orthogonal_mean_m: f64,
    /// Largest |s − s_orthogonal| over interior points, metres.
    pub s_vs_orthogonal_max_m: f64,
    /// Largest |d − d_orthogonal| over interior points, metres.
    pub d_vs_orthogonal_max_m: f64,
}

/// Runs a benchmark.
pub fn run(what: BenchCommand) -> Result<()> {
    match what {
        BenchCommand::Frenet(args) => {
            let report = bench_frenet(&args)?;
            if args.json {
                println!("{}", serde_json::to_string(&report)?);
            } else {
                print_frenet(&report);
            }
            Ok(())
        }
        BenchCommand::Av1(args) => crate::bench_av1::run(&args),
        BenchCommand::Prep(args) => crate::prep_cmd::run_bench(&args),
        BenchCommand::Split(args) => crate::split_cmd::run_bench(&args),
        BenchCommand::Nn(args) => {
            bench_nn(&args);
            Ok(())
        }
    }
}

/// Runs `f` `repeats` times and returns the fastest wall time in seconds.
pub(crate) fn fastest<F: FnMut()>(repeats: usize, mut f: F) -> f64 {
    (0..repeats.max(1))
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn bench_frenet(args: &FrenetBenchArgs) -> Result<FrenetBenchReport> {
    let w = workload::generate(args.points, args.seed).context("generating the workload")?;
    let n = w.point_count();
    let centerlines: Vec<Vec<Point2>> = w.paths.iter().map(|p| p.vertices().to_vec()).collect();
    let construct_s = fastest(args.repeats, || {
        for c in &centerlines {
            black_box(frenet::ReferencePath::new(black_box(c)).ok());
        }
    });

    let mut forward: Vec<Vec<FrenetPoint>> = w
        .trajectories
        .iter()
        .map(|t| Vec::with_capacity(t.points.len()))
        .collect();
    let forward_s = fastest(args.repeats, || {
        for (t, out) in w.trajectories.iter().zip(forward.iter_mut()) {
            out.clear();
            // Inputs are finite by construction; an error would leave `out` short,
            // which the mismatch count below reports.
            let _ = w.paths[t.path].to_frenet_into(&t.points, out);
        }
    });

    let sd: Vec<Vec<(f64, f64)>> = forward
        .iter()
        .map(|f| f.iter().map(|p| (p.s, p.d)).collect())
        .collect();
    let mut back: Vec<Vec<Point2>> = sd.iter().map(|v| Vec::with_capacity(v.len())).collect();
    let inverse_s = fastest(args.repeats, || {
        for ((t, sd), out) in w.trajectories.iter().zip(&sd).zip(back.iter_mut()) {
            out.clear();
            let _ = w.paths[t.path].to_cartesian_into(sd, out);
        }
    });

    let mut brute: Vec<FrenetPoint> = Vec::with_capacity(n);
    let brute_s = fastest(args.repeats, || {
        brute.clear();
        for t in &w.trajectories {
            let path = &w.paths[t.path];
            brute.extend(
                t.points
                    .iter()
                    .filter_map(|&p| path.to_frenet_brute_force(p).ok()),
            );
        }
    });

    let mut report = FrenetBenchReport {
        points: n,
        paths: w.paths.len(),
        seed: args.seed,
        forward_pts_per_s: n as f64 / forward_s,
        inverse_pts_per_s: n as f64 / inverse_s,
        brute_force_pts_per_s: n as f64 / brute_s,
        forward_speedup_vs_brute_force: brute_s / forward_s,
        path_construction_per_s: w.paths.len() as f64 / construct_s,
        roundtrip_mean_m: 0.0,
        roundtrip_max_m: 0.0,
        nan_count: 0,
        ambiguous_count: 0,
        sweep_mismatch_count: 0,
        s_vs_orthogonal_mean_m: 0.0,
        s_vs_orthogonal_max_m: 0.0,
        d_vs_orthogonal_max_m: 0.0,
    };
    let (mut err_sum, mut ortho_sum, mut interior) = (0.0, 0.0, 0usize);
    let mut brute_iter = brute.iter();
    for ((t, f), b) in w.trajectories.iter().zip(&forward).zip(&back) {
        let path = &w.paths[t.path];
        if f.len() != t.points.len() || b.len() != t.points.len() {
            report.sweep_mismatch_count += t.points.len();
            continue;
        }
        for ((q, fp), bp) in t.points.iter().zip(f).zip(b) {
            report.nan_count += [fp.s, fp.d, bp.x, bp.y]
                .iter()
                .filter(|v| !v.is_finite())
                .count();
            if brute_iter.next() != Some(fp) {
                report.sweep_mismatch_count += 1;
            }
            let err = bp.distance(*q);
            err_sum += err;
            report.roundtrip_max_m = report.roundtrip_max_m.max(err);
            match fp.status {
                Status::Ambiguous => report.ambiguous_count += 1,
                Status::Interior => {
                    let (s, d) = path.orthogonal_projection(*q)?;
                    let ds = (s - fp.s).abs();
                    ortho_sum += ds;
                    interior += 1;
                    report.s_vs_orthogonal_max_m = report.s_vs_orthogonal_max_m.max(ds);
                    report.d_vs_orthogonal_max_m =
                        report.d_vs_orthogonal_max_m.max((d - fp.d).abs());
                }
                Status::BeforeStart | Status::AfterEnd => {}
            }
        }
    }
    report.roundtrip_mean_m = err_sum / n.max(1) as f64;
    report.s_vs_orthogonal_mean_m = ortho_sum / interior.max(1) as f64;
    Ok(report)
}

fn print_frenet(r: &FrenetBenchReport) {
    let m = |x: f64| x / 1e6;
    println!(
        "frenet transform benchmark: {} points on {} paths (seed {}), one thread",
        r.points, r.paths, r.seed
    );
    println!(
        "  forward (sweep)        {:>9.2} M pts/s   target >= 20",
        m(r.forward_pts_per_s)
    );
    println!(
        "  inverse (walk)         {:>9.2} M pts/s   target >= 50",
        m(r.inverse_pts_per_s)
    );
    println!(
        "  brute force (oracle)   {:>9.2} M pts/s",
        m(r.brute_force_pts_per_s)
    );
    println!(
        "  forward / brute force  {:>9.2} x         target >= 4",
        r.forward_speedup_vs_brute_force
    );
    println!(
        "  path construction      {:>9.3} M paths/s",
        m(r.path_construction_per_s)
    );
    println!(
        "  round trip error       mean {:.3e} m, max {:.3e} m   target mean < 1e-6, max < 1e-3",
        r.roundtrip_mean_m, r.roundtrip_max_m
    );
    println!(
        "  s - s_orthogonal       mean {:.3e} m, max {:.3e} m (interior points); max |d - d_orth| {:.3e} m",
        r.s_vs_orthogonal_mean_m, r.s_vs_orthogonal_max_m, r.d_vs_orthogonal_max_m
    );
    println!(
        "  NaN/inf outputs {}, ambiguous points {}, sweep != brute force {}",
        r.nan_count, r.ambiguous_count, r.sweep_mismatch_count
    );
}
