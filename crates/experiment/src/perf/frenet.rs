//! `bench frenet`: the Cartesian ↔ Frenét transform on Argoverse-like centerlines.

use std::hint::black_box;

use frenet::{FrenetPoint, Point2, Status, workload};
use serde::Serialize;

use super::fastest;
use crate::Result;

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
    /// The hard cases: dense and winding paths, scattered points.
    pub hard: Vec<HardCase>,
}

/// One hard case of `bench frenet`: a path and points in the order given.
#[derive(Debug, Serialize)]
pub struct HardCase {
    /// What the case is.
    pub name: String,
    /// Vertices of the path.
    pub vertices: usize,
    /// Points transformed.
    pub points: usize,
    /// City → Frenét through a sweep over the points in order, points per
    /// second, one thread.
    pub forward_pts_per_s: f64,
    /// Points (of the first [`HARD_CHECKED`]) whose result differs from the
    /// brute force (must be 0).
    pub mismatch_count: usize,
}

/// Points of each hard case checked against the brute force.
pub const HARD_CHECKED: usize = 100_000;

/// The hard cases on `points` points each: 50-point trajectories 1 m off
/// the dense winding path and 0–4 m off the S-bend, and scattered points
/// around both, in random order.
fn hard_cases(points: usize, seed: u64, repeats: usize) -> Result<Vec<HardCase>> {
    let winding = frenet::ReferencePath::new(&workload::dense_winding())?;
    let bend = frenet::ReferencePath::new(&workload::s_bend())?;
    let per = points.div_ceil(workload::TRAJECTORY_STEPS);
    let along = |path: &frenet::ReferencePath, offset: f64| -> Result<Vec<Point2>> {
        Ok(workload::trajectories_along(path, per, offset, seed)?
            .into_iter()
            .flatten()
            .collect())
    };
    let cases = [
        (
            "trajectories 1 m off the dense winding path",
            &winding,
            along(&winding, 1.0)?,
        ),
        ("trajectories 4 m off the S-bend", &bend, along(&bend, 4.0)?),
        (
            "scattered points, dense winding path",
            &winding,
            workload::scattered(&winding, points, seed)?,
        ),
        (
            "scattered points, S-bend",
            &bend,
            workload::scattered(&bend, points, seed)?,
        ),
    ];
    cases
        .into_iter()
        .map(|(name, path, pts)| {
            let mut out: Vec<FrenetPoint> = Vec::with_capacity(pts.len());
            let secs = fastest(repeats, || {
                out.clear();
                let mut sweep = path.sweep();
                out.extend(pts.iter().filter_map(|&p| sweep.to_frenet(p).ok()));
            });
            let mismatch_count = pts
                .iter()
                .zip(&out)
                .take(HARD_CHECKED)
                .filter(|&(&p, f)| path.to_frenet_brute_force(p).ok().as_ref() != Some(f))
                .count()
                + pts.len().saturating_sub(out.len());
            Ok(HardCase {
                name: name.to_string(),
                vertices: path.vertices().len(),
                points: pts.len(),
                forward_pts_per_s: pts.len() as f64 / secs,
                mismatch_count,
            })
        })
        .collect()
}

/// Times the transform on the benchmark workload of `points` trajectory points
/// (`frenet::workload`, seed `seed`), fastest of `repeats`, one thread, and checks
/// it against the brute force.
///
/// # Errors
/// The workload cannot be generated.
pub fn bench_frenet(points: usize, seed: u64, repeats: usize) -> Result<FrenetBenchReport> {
    let w = workload::generate(points, seed)?;
    let n = w.point_count();
    let centerlines: Vec<Vec<Point2>> = w.paths.iter().map(|p| p.vertices().to_vec()).collect();
    let construct_s = fastest(repeats, || {
        for c in &centerlines {
            black_box(frenet::ReferencePath::new(black_box(c)).ok());
        }
    });

    let mut forward: Vec<Vec<FrenetPoint>> = w
        .trajectories
        .iter()
        .map(|t| Vec::with_capacity(t.points.len()))
        .collect();
    let forward_s = fastest(repeats, || {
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
    let inverse_s = fastest(repeats, || {
        for ((t, sd), out) in w.trajectories.iter().zip(&sd).zip(back.iter_mut()) {
            out.clear();
            let _ = w.paths[t.path].to_city_into(sd, out);
        }
    });

    let mut brute: Vec<FrenetPoint> = Vec::with_capacity(n);
    let brute_s = fastest(repeats, || {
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
        seed,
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
        hard: hard_cases(points, seed, repeats)?,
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

/// The report as the table `frenetshift bench frenet` prints.
impl std::fmt::Display for FrenetBenchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let r = self;
        let m = |x: f64| x / 1e6;
        writeln!(
            f,
            "frenet transform benchmark: {} points on {} paths (seed {}), one thread",
            r.points, r.paths, r.seed
        )?;
        writeln!(
            f,
            "  forward (sweep)        {:>9.2} M pts/s   target >= 20",
            m(r.forward_pts_per_s)
        )?;
        writeln!(
            f,
            "  inverse (walk)         {:>9.2} M pts/s   target >= 50",
            m(r.inverse_pts_per_s)
        )?;
        writeln!(
            f,
            "  brute force (oracle)   {:>9.2} M pts/s",
            m(r.brute_force_pts_per_s)
        )?;
        writeln!(
            f,
            "  forward / brute force  {:>9.2} x         target >= 4",
            r.forward_speedup_vs_brute_force
        )?;
        writeln!(
            f,
            "  path construction      {:>9.3} M paths/s",
            m(r.path_construction_per_s)
        )?;
        writeln!(
            f,
            "  round trip error       mean {:.3e} m, max {:.3e} m   target mean < 1e-6, max < 1e-3",
            r.roundtrip_mean_m, r.roundtrip_max_m
        )?;
        writeln!(
            f,
            "  s - s_orthogonal       mean {:.3e} m, max {:.3e} m (interior points); max |d - d_orth| {:.3e} m",
            r.s_vs_orthogonal_mean_m, r.s_vs_orthogonal_max_m, r.d_vs_orthogonal_max_m
        )?;
        writeln!(
            f,
            "  NaN/inf outputs {}, ambiguous points {}, sweep != brute force {}",
            r.nan_count, r.ambiguous_count, r.sweep_mismatch_count
        )?;
        writeln!(
            f,
            "  hard cases (one thread; results checked against the brute force on the first {HARD_CHECKED}):"
        )?;
        for h in &r.hard {
            writeln!(
                f,
                "    {:<46} {:>3} vertices  {:>7.2} M pts/s  != brute force {}",
                h.name,
                h.vertices,
                m(h.forward_pts_per_s),
                h.mismatch_count
            )?;
        }
        Ok(())
    }
}
