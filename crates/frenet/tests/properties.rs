//! Property tests: round trips, rigid-motion invariance, and sweep == brute force.

use common::SplitMix64;
use frenet::workload::{self, PathKind};
use frenet::{Point2, ReferencePath, Status};
use proptest::prelude::*;

/// A kinked polyline: random segment lengths (0.5–20 m) and turns (±120°) at a
/// city-scale offset.
fn kinked_path() -> impl Strategy<Value = Vec<Point2>> {
    (
        -5000.0..5000.0f64,
        -5000.0..5000.0f64,
        0.0..std::f64::consts::TAU,
        prop::collection::vec((0.5..20.0f64, -120.0..120.0f64), 1..12),
    )
        .prop_map(|(x0, y0, h0, steps)| {
            let mut pts = vec![Point2::new(x0, y0)];
            let mut h = h0;
            for (len, turn_deg) in steps {
                let last = pts[pts.len() - 1];
                pts.push(Point2::new(last.x + len * h.cos(), last.y + len * h.sin()));
                h += turn_deg.to_radians();
            }
            pts
        })
}

/// A smooth Argoverse-like centerline from the benchmark generator, with its
/// smallest radius of curvature.
fn smooth_path() -> impl Strategy<Value = (Vec<Point2>, f64)> {
    (any::<u64>(), 0..3usize).prop_map(|(seed, k)| {
        let kind = [PathKind::Straight, PathKind::Arc, PathKind::SBend][k];
        workload::centerline(kind, &mut SplitMix64::new(seed))
    })
}

/// Random points around a path: near random vertices, within `spread` metres.
fn points_near(path: &ReferencePath, seed: u64, count: usize, spread: f64) -> Vec<Point2> {
    let mut rng = SplitMix64::new(seed);
    let v = path.vertices();
    (0..count)
        .map(|_| {
            let c = v[rng.range(0, v.len() - 1)];
            Point2::new(
                c.x + rng.uniform(-spread, spread),
                c.y + rng.uniform(-spread, spread),
            )
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// City → Frenét → city is exact for every point not flagged ambiguous, on
    /// kinked paths (wedges, concave sides, extensions, far points included).
    #[test]
    fn roundtrip_kinked(pts in kinked_path(), seed in any::<u64>()) {
        let path = ReferencePath::new(&pts).expect("valid");
        for q in points_near(&path, seed, 64, 30.0) {
            let f = path.to_frenet(q).expect("finite");
            prop_assert!(f.s.is_finite() && f.d.is_finite());
            if f.status != Status::Ambiguous {
                let back = path.to_city(f.s, f.d).expect("finite");
                prop_assert!(back.distance(q) < 1e-7, "{q:?} -> {f:?} -> {back:?}");
            }
        }
    }

    /// Frenét → city → Frenét is exact on smooth paths for |d| below half the
    /// smallest radius of curvature and away from self-approach.
    #[test]
    fn roundtrip_smooth_from_frenet((pts, radius) in smooth_path(), seed in any::<u64>()) {
        let path = ReferencePath::new(&pts).expect("valid");
        let mut rng = SplitMix64::new(seed);
        let d_max = (0.5 * radius).min(4.0);
        for _ in 0..64 {
            let s = rng.uniform(-10.0, path.length_m() + 10.0);
            let d = rng.uniform(-d_max, d_max);
            let q = path.to_city(s, d).expect("finite");
            let f = path.to_frenet(q).expect("finite");
            prop_assert!((f.s - s).abs() < 1e-8 && (f.d - d).abs() < 1e-8, "({s}, {d}) -> {f:?}");
            prop_assert_ne!(f.status, Status::Ambiguous);
        }
    }

    /// Moving path and points together by a rigid motion leaves (s, d) unchanged.
    #[test]
    fn invariant_under_rigid_motion(
        (pts, radius) in smooth_path(),
        seed in any::<u64>(),
        angle in 0.0..std::f64::consts::TAU,
        tx in -3000.0..3000.0f64,
        ty in -3000.0..3000.0f64,
    ) {
        let (c, s) = (angle.cos(), angle.sin());
        let moved = |p: Point2| Point2::new(c * p.x - s * p.y + tx, s * p.x + c * p.y + ty);
        let path = ReferencePath::new(&pts).expect("valid");
        let moved_pts: Vec<Point2> = pts.iter().map(|&p| moved(p)).collect();
        let moved_path = ReferencePath::new(&moved_pts).expect("valid");
        let mut rng = SplitMix64::new(seed);
        let d_max = (0.5 * radius).min(4.0);
        for _ in 0..64 {
            let q = path
                .to_city(rng.uniform(0.0, path.length_m()), rng.uniform(-d_max, d_max))
                .expect("finite");
            let a = path.to_frenet(q).expect("finite");
            let b = moved_path.to_frenet(moved(q)).expect("finite");
            prop_assert!((a.s - b.s).abs() < 1e-7 && (a.d - b.d).abs() < 1e-7, "{a:?} vs {b:?}");
        }
    }

    /// The sweep over a random walk of points equals the brute force exactly,
    /// including the status.
    #[test]
    fn sweep_equals_brute_force(pts in kinked_path(), seed in any::<u64>(), step in 0.1..6.0f64) {
        let path = ReferencePath::new(&pts).expect("valid");
        let mut rng = SplitMix64::new(seed);
        let start = points_near(&path, seed, 1, 10.0)[0];
        let mut q = start;
        let mut walk = Vec::with_capacity(80);
        for _ in 0..80 {
            walk.push(q);
            q = Point2::new(q.x + rng.uniform(-step, step), q.y + rng.uniform(-step, step));
        }
        let swept = path.to_frenet_trajectory(&walk).expect("finite");
        for (q, f) in walk.iter().zip(&swept) {
            prop_assert_eq!(*f, path.to_frenet_brute_force(*q).expect("finite"), "at {:?}", q);
        }
    }
}

/// The whole benchmark workload: sweep == brute force, exact round trip, no NaN.
#[test]
fn workload_sweep_matches_brute_force_and_roundtrips() {
    let w = workload::generate(30_000, 11).expect("workload");
    let mut worst: f64 = 0.0;
    for t in &w.trajectories {
        let path = &w.paths[t.path];
        let f = path.to_frenet_trajectory(&t.points).expect("finite");
        let sd: Vec<(f64, f64)> = f.iter().map(|p| (p.s, p.d)).collect();
        let back = path.to_city_trajectory(&sd).expect("finite");
        for ((q, fp), b) in t.points.iter().zip(&f).zip(&back) {
            assert_eq!(*fp, path.to_frenet_brute_force(*q).expect("finite"));
            assert_ne!(fp.status, Status::Ambiguous, "{q:?}");
            assert_eq!(*b, path.to_city(fp.s, fp.d).expect("finite"));
            worst = worst.max(b.distance(*q));
        }
    }
    assert!(worst < 1e-6, "worst round trip error {worst} m");
}

/// Dense grids of points around shapes that fold back on themselves (zigzags whose
/// fans overlap inside one chunk, a hairpin, a spiral): sweep and single-point
/// search both equal the brute force everywhere, in row-major sweep order.
#[test]
fn grids_around_folded_shapes_match_brute_force() {
    let spiral: Vec<(f64, f64)> = (0..120)
        .map(|k| {
            let a = k as f64 * 0.15;
            let r = 5.0 + 0.8 * a;
            (r * a.cos(), r * a.sin())
        })
        .collect();
    let shapes: Vec<Vec<(f64, f64)>> = vec![
        vec![
            (0.0, 0.0),
            (4.0, 0.0),
            (6.0, 2.0),
            (8.0, 2.0),
            (10.0, 0.0),
            (14.0, 0.0),
        ],
        vec![
            (0.0, 0.0),
            (10.0, 0.0),
            (12.0, 1.0),
            (12.5, 3.0),
            (12.0, 5.0),
            (10.0, 6.0),
            (0.0, 6.0),
        ],
        vec![
            (0.0, 0.0),
            (3.0, 1.0),
            (6.0, 0.0),
            (9.0, 1.0),
            (12.0, 0.0),
            (15.0, 1.0),
        ],
        spiral,
    ];
    for shape in shapes {
        let pts: Vec<Point2> = shape.iter().map(|&(x, y)| Point2::new(x, y)).collect();
        let path = ReferencePath::new(&pts).expect("valid");
        let (min_x, max_x) = pts
            .iter()
            .fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.x), a.1.max(p.x)));
        let (min_y, max_y) = pts
            .iter()
            .fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.y), a.1.max(p.y)));
        let mut grid = Vec::new();
        for i in 0..120 {
            for j in 0..120 {
                grid.push(Point2::new(
                    min_x - 25.0 + (max_x - min_x + 50.0) * j as f64 / 119.0,
                    min_y - 25.0 + (max_y - min_y + 50.0) * i as f64 / 119.0,
                ));
            }
        }
        let swept = path.to_frenet_trajectory(&grid).expect("finite");
        for (q, f) in grid.iter().zip(&swept) {
            let oracle = path.to_frenet_brute_force(*q).expect("finite");
            assert_eq!(*f, oracle, "sweep at {q:?}");
            assert_eq!(
                path.to_frenet(*q).expect("finite"),
                oracle,
                "single point at {q:?}"
            );
        }
    }
}
