//! A deterministic benchmark workload of Argoverse-like lane centerlines and
//! trajectories, shared by `frenetshift bench frenet`, the criterion benchmark and
//! the tests.
//!
//! Centerlines: straight lines, arcs of radius 10–200 m (with straight lead-in and
//! lead-out, at most 180° of turn), and S-bends (two opposite arcs of at most 90°
//! each); 20–200 vertices spaced 1–2 m; each placed at a random orientation and
//! within ±5 km of the city origin. Trajectories: 50 points at 10 Hz with speed
//! 0–20 m/s, mild acceleration, and a lateral offset that drifts within ±4 m (and
//! within half the tightest radius of the path, so every point lies in the model's
//! valid domain).

use common::SplitMix64;

use crate::{FrenetError, Point2, ReferencePath};

/// Points per generated trajectory (Argoverse 1: 20 observed + 30 future).
pub const TRAJECTORY_STEPS: usize = 50;
/// Sampling interval of the trajectories, seconds (10 Hz).
pub const STEP_S: f64 = 0.1;
/// Largest lateral offset of a generated trajectory point, metres.
pub const MAX_ABS_D_M: f64 = 4.0;
/// Trajectories generated per path.
const TRAJECTORIES_PER_PATH: usize = 10;

/// The shape family of a generated centerline.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PathKind {
    /// A straight line.
    Straight,
    /// Straight lead-in, one arc (radius 10–200 m, at most 180°), straight lead-out.
    Arc,
    /// Two arcs of opposite direction, each at most 90°.
    SBend,
}

/// One generated trajectory along one of the workload's paths.
#[derive(Clone, Debug)]
pub struct Trajectory {
    /// Index into [`Workload::paths`].
    pub path: usize,
    /// The points in the city frame.
    pub points: Vec<Point2>,
}

/// Paths and trajectories for benchmarking and testing the transform.
#[derive(Clone, Debug)]
pub struct Workload {
    /// The reference paths, city frame.
    pub paths: Vec<ReferencePath>,
    /// Shape family of each path.
    pub kinds: Vec<PathKind>,
    /// The trajectories, [`TRAJECTORY_STEPS`] points each.
    pub trajectories: Vec<Trajectory>,
}

impl Workload {
    /// Total number of trajectory points.
    pub fn point_count(&self) -> usize {
        self.trajectories.iter().map(|t| t.points.len()).sum()
    }
}

/// Generates a centerline polyline of the given kind (city frame) and the
/// smallest radius of curvature on it (metres; infinite for a straight line).
pub fn centerline(kind: PathKind, rng: &mut SplitMix64) -> (Vec<Point2>, f64) {
    let vertices = rng.range(20, 200);
    let spacing_m = rng.uniform(1.0, 2.0);
    let segments = vertices - 1;
    let radius_m = rng.uniform(10.0, 200.0);
    let sign = if rng.unit() < 0.5 { -1.0 } else { 1.0 };
    // Curvature (1/m) of each segment.
    let mut curvature = vec![0.0; segments];
    let mut min_radius_m = f64::INFINITY;
    match kind {
        PathKind::Straight => {}
        PathKind::Arc => {
            let max_arc_segments = ((std::f64::consts::PI * radius_m / spacing_m) as usize).max(1);
            let arc = rng
                .range(segments / 3, segments)
                .min(max_arc_segments)
                .max(1);
            let lead_in = rng.range(0, segments - arc);
            curvature[lead_in..lead_in + arc].fill(sign / radius_m);
            min_radius_m = radius_m;
        }
        PathKind::SBend => {
            let max_half = ((std::f64::consts::FRAC_PI_2 * radius_m / spacing_m) as usize).max(1);
            let half = (segments / 2).min(max_half).max(1);
            let lead_in = (segments - 2 * half) / 2;
            curvature[lead_in..lead_in + half].fill(sign / radius_m);
            curvature[lead_in + half..lead_in + 2 * half].fill(-sign / radius_m);
            min_radius_m = radius_m;
        }
    }
    let mut heading = rng.uniform(0.0, std::f64::consts::TAU);
    let mut p = Point2::new(rng.uniform(-5000.0, 5000.0), rng.uniform(-5000.0, 5000.0));
    let mut points = Vec::with_capacity(vertices);
    points.push(p);
    for &k in &curvature {
        // Chord of an arc of length `spacing_m`: rotate by half the arc's turn first.
        let turn = k * spacing_m;
        heading += turn / 2.0;
        p = Point2::new(
            p.x + spacing_m * heading.cos(),
            p.y + spacing_m * heading.sin(),
        );
        heading += turn / 2.0;
        points.push(p);
    }
    (points, min_radius_m)
}

/// Generates about `total_points` trajectory points (rounded up to whole
/// trajectories) along `ceil(trajectories / 10)` paths, deterministically from `seed`.
///
/// # Errors
/// Only if a generated path is invalid, which would be a bug in the generator.
pub fn generate(total_points: usize, seed: u64) -> Result<Workload, FrenetError> {
    let mut rng = SplitMix64::new(seed);
    let trajectories = total_points.div_ceil(TRAJECTORY_STEPS).max(1);
    let path_count = trajectories.div_ceil(TRAJECTORIES_PER_PATH);
    let mut paths = Vec::with_capacity(path_count);
    let mut kinds = Vec::with_capacity(path_count);
    let mut limits = Vec::with_capacity(path_count);
    for k in 0..path_count {
        let kind = [PathKind::Straight, PathKind::Arc, PathKind::SBend][k % 3];
        let (points, min_radius_m) = centerline(kind, &mut rng);
        paths.push(ReferencePath::new(&points)?);
        kinds.push(kind);
        limits.push(MAX_ABS_D_M.min(0.5 * min_radius_m));
    }
    let mut out = Vec::with_capacity(trajectories);
    for t in 0..trajectories {
        let path_index = t / TRAJECTORIES_PER_PATH;
        let path = &paths[path_index];
        let d_max = limits[path_index];
        let mut s = rng.uniform(-5.0, 0.7 * path.length_m());
        let mut speed = rng.uniform(0.0, 20.0);
        let accel = rng.uniform(-2.0, 2.0);
        let mut d = rng.uniform(-d_max, d_max);
        let drift = rng.uniform(-1.0, 1.0);
        let mut sweep = path.sweep();
        let mut points = Vec::with_capacity(TRAJECTORY_STEPS);
        for _ in 0..TRAJECTORY_STEPS {
            points.push(sweep.to_city(s, d)?);
            speed = (speed + accel * STEP_S).max(0.0);
            s += speed * STEP_S;
            d = (d + drift * STEP_S).clamp(-d_max, d_max);
        }
        out.push(Trajectory {
            path: path_index,
            points,
        });
    }
    Ok(Workload {
        paths,
        kinds,
        trajectories: out,
    })
}

/// The hard case of the transform's search: a dense winding centerline, 400
/// vertices 0.15 m apart (60 m), turning back and forth with radii down to
/// about 1.3 m, with one vertical stretch (12 m straight up, entered and left
/// at a right angle), placed far from the origin.
pub fn dense_winding() -> Vec<Point2> {
    const SPACING_M: f64 = 0.15;
    let heading = |s: f64| {
        let wave = |s: f64| 1.0 * (std::f64::consts::TAU * s / 8.0).sin();
        if s < 24.0 {
            wave(s)
        } else if s < 36.0 {
            std::f64::consts::FRAC_PI_2
        } else {
            wave(s - 36.0)
        }
    };
    let mut p = Point2::new(4_000.0, -2_500.0);
    let mut points = Vec::with_capacity(400);
    points.push(p);
    for k in 1..400 {
        let h = heading((k as f64 - 0.5) * SPACING_M);
        p = Point2::new(p.x + SPACING_M * h.cos(), p.y + SPACING_M * h.sin());
        points.push(p);
    }
    points
}

/// The Python package's benchmark centerline: an S-bend, 200 vertices,
/// `x = 200 t`, `y = 20 sin(2π t)` for `t` in `[0, 1]`.
pub fn s_bend() -> Vec<Point2> {
    (0..200)
        .map(|k| {
            let t = k as f64 / 199.0;
            Point2::new(200.0 * t, 20.0 * (std::f64::consts::TAU * t).sin())
        })
        .collect()
}

/// `count` trajectories of [`TRAJECTORY_STEPS`] points along `path`, each at
/// a constant offset of ±`offset_m` (sign and start drawn from `seed`) and a
/// speed of 2–15 m/s, starting anywhere before 70% of the path.
///
/// # Errors
/// Only if the inverse transform fails, which would be a bug.
pub fn trajectories_along(
    path: &ReferencePath,
    count: usize,
    offset_m: f64,
    seed: u64,
) -> Result<Vec<Vec<Point2>>, FrenetError> {
    let mut rng = SplitMix64::new(seed);
    (0..count)
        .map(|_| {
            let d = if rng.unit() < 0.5 {
                -offset_m
            } else {
                offset_m
            };
            let start = rng.uniform(0.0, 0.7 * path.length_m());
            let speed = rng.uniform(2.0, 15.0);
            let sd: Vec<(f64, f64)> = (0..TRAJECTORY_STEPS)
                .map(|k| (start + speed * STEP_S * k as f64, d))
                .collect();
            path.to_city_trajectory(&sd)
        })
        .collect()
}

/// `count` scattered points around `path` in random order: half on a grid
/// over its bounding box grown by 10 m, half samples along it with offsets
/// within ±3 m (a lane's points), shuffled by `seed`.
///
/// # Errors
/// Only if the inverse transform fails, which would be a bug.
pub fn scattered(
    path: &ReferencePath,
    count: usize,
    seed: u64,
) -> Result<Vec<Point2>, FrenetError> {
    let mut rng = SplitMix64::new(seed);
    let v = path.vertices();
    let (mut lo, mut hi) = (v[0], v[0]);
    for p in v {
        lo = Point2::new(lo.x.min(p.x), lo.y.min(p.y));
        hi = Point2::new(hi.x.max(p.x), hi.y.max(p.y));
    }
    let grid = count / 2;
    let side = (grid as f64).sqrt().ceil().max(1.0) as usize;
    let mut points = Vec::with_capacity(count);
    for k in 0..grid {
        let (i, j) = (k % side, k / side);
        let fx = (i as f64 + 0.5) / side as f64;
        let fy = (j as f64 + 0.5) / side as f64;
        points.push(Point2::new(
            lo.x - 10.0 + fx * (hi.x - lo.x + 20.0),
            lo.y - 10.0 + fy * (hi.y - lo.y + 20.0),
        ));
    }
    while points.len() < count {
        let s = rng.uniform(0.0, path.length_m());
        let d = rng.uniform(-3.0, 3.0);
        points.push(path.to_city(s, d)?);
    }
    rng.shuffle(&mut points);
    Ok(points)
}
