//! Named geometric cases for the transform: each asserts exact values or invariants
//! that a wrong joint model, sign convention or projection would break.

use frenet::{FrenetError, FrenetPoint, Point2, ReferencePath, Status};

fn p(x: f64, y: f64) -> Point2 {
    Point2::new(x, y)
}

fn path(points: &[(f64, f64)]) -> ReferencePath {
    let pts: Vec<Point2> = points.iter().map(|&(x, y)| p(x, y)).collect();
    ReferencePath::new(&pts).expect("valid path")
}

/// Forward with the fast search, checks it equals the brute force, returns it.
fn fwd(path: &ReferencePath, q: Point2) -> FrenetPoint {
    let fast = path.to_frenet(q).expect("finite");
    let oracle = path.to_frenet_brute_force(q).expect("finite");
    assert_eq!(
        fast, oracle,
        "fast search differs from the brute force at {q:?}"
    );
    fast
}

fn roundtrip_error(path: &ReferencePath, q: Point2) -> f64 {
    let f = fwd(path, q);
    path.to_city(f.s, f.d).expect("finite").distance(q)
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn vertical_segment_upwards() {
    let up = path(&[(3.0, -10.0), (3.0, 10.0)]);
    let f = fwd(&up, p(1.0, 0.0)); // 2 m west = left of north
    assert_eq!((f.s, f.d, f.status), (10.0, 2.0, Status::Interior));
    let f = fwd(&up, p(4.5, 5.0)); // east = right
    assert_eq!((f.s, f.d), (15.0, -1.5));
    assert_eq!(up.to_city(15.0, -1.5).expect("finite"), p(4.5, 5.0));
    assert!(close(
        up.tangent_angle_at(3.0),
        std::f64::consts::FRAC_PI_2,
        1e-15
    ));
}

#[test]
fn vertical_segment_downwards() {
    let down = path(&[(3.0, 10.0), (3.0, -10.0)]);
    let f = fwd(&down, p(1.0, 0.0)); // west = right of south
    assert_eq!((f.s, f.d, f.status), (10.0, -2.0, Status::Interior));
    let f = fwd(&down, p(4.5, 5.0)); // east = left of south
    assert_eq!((f.s, f.d), (5.0, 1.5));
}

#[test]
fn duplicated_vertices_are_dropped() {
    let with_dups = path(&[
        (0.0, 0.0),
        (0.0, 0.0),
        (5.0, 0.0),
        (5.0, 0.0),
        (5.0, 0.0),
        (10.0, 0.0),
    ]);
    let clean = path(&[(0.0, 0.0), (5.0, 0.0), (10.0, 0.0)]);
    assert_eq!(with_dups.segment_count(), 2);
    assert_eq!(with_dups.length_m(), 10.0);
    for q in [p(2.0, 1.0), p(7.0, -3.0), p(-1.0, 0.5), p(12.0, 2.0)] {
        assert_eq!(fwd(&with_dups, q), fwd(&clean, q));
    }
}

#[test]
fn construction_errors() {
    assert_eq!(
        ReferencePath::new(&[p(1.0, 1.0)]).expect_err("must fail"),
        FrenetError::TooFewPoints { distinct: 1 }
    );
    assert_eq!(
        ReferencePath::new(&[]).expect_err("must fail"),
        FrenetError::TooFewPoints { distinct: 0 }
    );
    assert!(matches!(
        ReferencePath::new(&[p(0.0, 0.0), p(f64::INFINITY, 0.0)]),
        Err(FrenetError::BadVertex { index: 1, .. })
    ));
    assert!(matches!(
        ReferencePath::new(&[p(0.0, 0.0), p(1.0, 0.0), p(0.0, 0.0)]),
        Err(FrenetError::Cusp { index: 1, .. })
    ));
    let straight = path(&[(0.0, 0.0), (1.0, 0.0)]);
    assert!(matches!(
        straight.to_frenet(p(f64::NAN, 0.0)),
        Err(FrenetError::BadInput { index: 0, .. })
    ));
    assert!(matches!(
        straight.to_city(0.0, f64::NEG_INFINITY),
        Err(FrenetError::BadInput { .. })
    ));
    let err = straight
        .to_frenet_trajectory(&[p(0.0, 0.0), p(0.5, 1e10)])
        .expect_err("must fail");
    assert!(matches!(err, FrenetError::BadInput { index: 1, .. }));
}

/// A 60° left kink at the origin: (−10, 0) → (0, 0) → 10 m at 60°.
fn kink() -> ReferencePath {
    let a = 60f64.to_radians();
    path(&[(-10.0, 0.0), (0.0, 0.0), (10.0 * a.cos(), 10.0 * a.sin())])
}

#[test]
fn kink_convex_wedge_is_continuous_monotone_and_invertible() {
    let path = kink();
    // The convex side of a left turn is the right side. Sweep a circle of radius
    // 2 m around the vertex from the first segment's right normal (−90°) to the
    // second segment's right normal (60° − 90° = −30°), through the wedge.
    let steps = 2000;
    let mut prev: Option<FrenetPoint> = None;
    let mut max_jump: f64 = 0.0;
    for k in 0..=steps {
        let ang = (-100.0 + 80.0 * k as f64 / steps as f64).to_radians();
        let q = p(2.0 * ang.cos(), 2.0 * ang.sin());
        let f = fwd(&path, q);
        assert_eq!(f.status, Status::Interior);
        assert!(f.d < 0.0, "convex side is to the right: {f:?}");
        assert!(
            roundtrip_error(&path, q) < 1e-12,
            "wedge point {q:?} must invert"
        );
        if let Some(prev) = prev {
            assert!(
                f.s >= prev.s - 1e-12,
                "s must not decrease: {prev:?} -> {f:?}"
            );
            max_jump = max_jump.max(f.s - prev.s);
        }
        prev = Some(f);
    }
    // Continuity: 80° of a 2 m circle over 2000 steps moves the point 1.4 mm a
    // step; no step may jump in s by more than a few times that.
    assert!(max_jump < 0.01, "s jumps by {max_jump} m inside the wedge");
    // At the vertex bisector, s is exactly the vertex's arc length.
    let bisector = (-60f64).to_radians();
    let f = fwd(&path, p(2.0 * bisector.cos(), 2.0 * bisector.sin()));
    assert!(close(f.s, 10.0, 1e-12), "{f:?}");
    assert!(close(f.d, -2.0 * 30f64.to_radians().cos(), 1e-12), "{f:?}");
}

#[test]
fn kink_concave_side() {
    let path = kink();
    // Inside the turn (left side): points near the bisector at 120° from +x.
    let bisector = 120f64.to_radians();
    let q = p(1.5 * bisector.cos(), 1.5 * bisector.sin());
    let f = fwd(&path, q);
    assert_eq!(f.status, Status::Interior);
    assert!(close(f.s, 10.0, 1e-12));
    assert!(f.d > 0.0);
    assert!(roundtrip_error(&path, q) < 1e-12);
    // Points 1 m left of the first segment, up to the bisector ray at 120°.
    for x in [-9.0, -5.0, -1.0, -0.7] {
        let q = p(x, 1.0);
        let f = fwd(&path, q);
        assert_eq!(f.d, 1.0, "d is the distance to the segment line");
        assert!(f.s <= 10.0 + 1e-12);
        assert!(roundtrip_error(&path, q) < 1e-12);
    }
}

#[test]
fn before_start_and_after_end_extend_the_end_segments() {
    let path = kink();
    let f = fwd(&path, p(-13.0, 2.0));
    assert_eq!((f.s, f.d, f.status), (-3.0, 2.0, Status::BeforeStart));
    assert!(roundtrip_error(&path, p(-13.0, 2.0)) < 1e-12);
    let a = 60f64.to_radians();
    let (t, n) = ((a.cos(), a.sin()), (-a.sin(), a.cos()));
    let q = p(14.0 * t.0 - 1.0 * n.0, 14.0 * t.1 - 1.0 * n.1);
    let f = fwd(&path, q);
    assert_eq!(f.status, Status::AfterEnd);
    assert!(close(f.s, 24.0, 1e-12) && close(f.d, -1.0, 1e-12), "{f:?}");
    assert!(roundtrip_error(&path, q) < 1e-12);
    // The inverse extends too.
    assert_eq!(path.to_city(-5.0, 0.0).expect("finite"), p(-15.0, 0.0));
}

/// Quarter circle of radius 10 around the origin, from (10, 0) counter-clockwise
/// to (0, 10), with vertices every 1°.
fn quarter_circle() -> ReferencePath {
    let pts: Vec<(f64, f64)> = (0..=90)
        .map(|k| {
            let a = (k as f64).to_radians();
            (10.0 * a.cos(), 10.0 * a.sin())
        })
        .collect();
    path(&pts)
}

#[test]
fn quarter_circle_inside_outside_centre_and_behind() {
    let arc = quarter_circle();
    let chord_len = 20.0 * (0.5f64.to_radians()).sin();
    assert!(close(arc.length_m(), 90.0 * chord_len, 1e-9));
    // On the concave (left) side, 5 m from the arc at 45°: d ≈ 5 (distance to the chord line).
    let q = p(
        5.0 * 45f64.to_radians().cos(),
        5.0 * 45f64.to_radians().sin(),
    );
    let f = fwd(&arc, q);
    assert_eq!(f.status, Status::Interior);
    assert!(close(f.s, arc.length_m() / 2.0, 1e-9), "{f:?}");
    // On the vertex bisector: distance to the chord line is 5 cos(0.5°).
    assert!(close(f.d, 5.0 * 0.5f64.to_radians().cos(), 1e-9), "{f:?}");
    assert!(roundtrip_error(&arc, q) < 1e-12);
    // Convex (right) side, 30 m out.
    let q = p(
        40.0 * 30f64.to_radians().cos(),
        40.0 * 30f64.to_radians().sin(),
    );
    let f = fwd(&arc, q);
    assert_eq!(f.status, Status::Interior);
    assert!(f.d < -29.0 && roundtrip_error(&arc, q) < 1e-9);
    // The centre is where every bisector meets: no unique representation.
    assert_eq!(fwd(&arc, p(0.0, 0.0)).status, Status::Ambiguous);
    // Behind the centre on the diagonal: equidistant from both extensions.
    let f = fwd(&arc, p(-3.0, -3.0));
    assert_eq!(f.status, Status::Ambiguous);
    assert!(f.s.is_finite() && f.d.is_finite());
    // Behind the centre off the diagonal: the nearer extension wins, and inverts.
    // The first chord heads at 90.5°; the point's coordinates along and left of it:
    let (t, n) = (90.5f64.to_radians(), 180.5f64.to_radians());
    let (dx, dy) = (-2.0 - 10.0, -5.0);
    let f = fwd(&arc, p(-2.0, -5.0));
    assert_eq!(f.status, Status::BeforeStart);
    assert!(close(f.s, dx * t.cos() + dy * t.sin(), 1e-12), "{f:?}");
    assert!(close(f.d, dx * n.cos() + dy * n.sin(), 1e-12), "{f:?}");
    assert!(roundtrip_error(&arc, p(-2.0, -5.0)) < 1e-12);
}

#[test]
fn u_turn_medial_line_is_ambiguous() {
    // Up at x = 0, a 180° turn made of two 90° corners, down at x = -4.
    let u = path(&[(0.0, 0.0), (0.0, 20.0), (-4.0, 20.0), (-4.0, 0.0)]);
    let f = fwd(&u, p(-2.0, 10.0));
    assert_eq!(f.status, Status::Ambiguous, "{f:?}");
    // Off the medial line the nearer leg wins and the point inverts exactly. The
    // 20 m legs end in 90° corners, so the interpolated normal tilts along them:
    // λ = u / (L + d (β − α)) = 10 / (20 − 1) on the first leg.
    let f = fwd(&u, p(-1.0, 10.0));
    assert_eq!((f.d, f.status), (1.0, Status::Interior));
    assert!(close(f.s, 200.0 / 19.0, 1e-12), "{f:?}");
    assert!(roundtrip_error(&u, p(-1.0, 10.0)) < 1e-12);
    let f = fwd(&u, p(-3.0, 10.0)); // east of the southbound leg: left
    assert_eq!(f.status, Status::Interior);
    assert!(
        close(f.s, 44.0 - 200.0 / 19.0, 1e-12) && close(f.d, 1.0, 1e-12),
        "{f:?}"
    );
}

#[test]
fn city_scale_offset_keeps_precision() {
    let base = (5123.456, -4987.654);
    let a = 23f64.to_radians();
    let pts: Vec<(f64, f64)> = (0..=60)
        .map(|k| {
            let s = k as f64 * 1.5;
            let bend = 0.002 * s * s; // a gentle curve, lateral offset in metres
            (
                base.0 + s * a.cos() - bend * a.sin(),
                base.1 + s * a.sin() + bend * a.cos(),
            )
        })
        .collect();
    let curve = path(&pts);
    let mut worst: f64 = 0.0;
    for k in 0..200 {
        let s = -5.0 + k as f64 * 0.49;
        for d in [-3.7, -1.0, 0.0, 0.4, 3.9] {
            let q = curve.to_city(s, d).expect("finite");
            let f = fwd(&curve, q);
            assert!(
                close(f.s, s, 1e-9) && close(f.d, d, 1e-9),
                "({s}, {d}) -> {f:?}"
            );
            worst = worst.max(curve.to_city(f.s, f.d).expect("finite").distance(q));
        }
    }
    assert!(worst < 1e-9, "round trip error {worst} m at city scale");
}

#[test]
fn headings_and_velocities_rotate_by_the_frame_tangent() {
    let path = kink();
    // On the first segment (heading east), tangent angle 0 before the tilt sets in.
    assert!(close(path.tangent_angle_at(-3.0), 0.0, 1e-15));
    // At the vertex the frame tangent is the mean direction, 30°.
    assert!(close(
        path.tangent_angle_at(10.0),
        30f64.to_radians(),
        1e-12
    ));
    assert!(close(
        path.tangent_angle_at(25.0),
        60f64.to_radians(),
        1e-12
    ));
    let h = path.heading_to_frenet(10.0, 45f64.to_radians());
    assert!(close(h, 15f64.to_radians(), 1e-12));
    assert!(close(
        path.heading_to_city(10.0, h),
        45f64.to_radians(),
        1e-12
    ));
    let v = path.velocity_to_frenet(10.0, (3.0, 4.0));
    let back = path.velocity_to_city(10.0, v);
    assert!(close(back.0, 3.0, 1e-12) && close(back.1, 4.0, 1e-12));
    assert!(close(v.0.hypot(v.1), 5.0, 1e-12));
    assert_eq!(
        path.heading_to_frenet(f64::NAN, f64::INFINITY),
        path.heading_to_frenet(0.0, 0.0)
    );
}

#[test]
fn orthogonal_projection_matches_in_straight_parts() {
    let path = kink();
    let (s, d) = path.orthogonal_projection(p(-5.0, 1.0)).expect("finite");
    let f = fwd(&path, p(-5.0, 1.0));
    assert_eq!(d, f.d);
    // The interpolated normals tilt along the first segment: s is shifted by at
    // most |d| tan(30°).
    assert!((s - f.s).abs() <= 30f64.to_radians().tan() + 1e-12);
}

/// On a circle sampled every 6° (radius 20 m), the true position of a point along
/// the curve is its polar angle. The interpolated normals track it far better
/// than orthogonal projection onto the chords, which jumps at every vertex.
#[test]
fn interpolated_normals_track_the_sampled_circle() {
    let (radius, step_deg) = (20.0, 6.0);
    let pts: Vec<(f64, f64)> = (0..=30)
        .map(|k| {
            let a = (k as f64 * step_deg).to_radians();
            (radius * a.cos(), radius * a.sin())
        })
        .collect();
    let arc = path(&pts);
    // Arc length per radian along the chords.
    let chord_per_rad = arc.length_m() / (30.0 * step_deg).to_radians();
    let (mut ours, mut orthogonal): (f64, f64) = (0.0, 0.0);
    // Skip the end chords, where the normal is the chord's own, not a bisector.
    for k in 60..1740 {
        let angle = (k as f64 * 0.1).to_radians();
        for r in [16.0, 18.5, 21.5, 24.0] {
            let q = p(r * angle.cos(), r * angle.sin());
            let truth = angle * chord_per_rad;
            let f = fwd(&arc, q);
            assert_eq!(f.status, Status::Interior);
            ours = ours.max((f.s - truth).abs());
            let (s, _) = arc.orthogonal_projection(q).expect("finite");
            orthogonal = orthogonal.max((s - truth).abs());
        }
    }
    eprintln!("max |s - polar position|: ours {ours:.4e} m, orthogonal {orthogonal:.4e} m");
    assert!(
        ours < 0.01,
        "interpolated normals: {ours} m from the polar position"
    );
    assert!(
        orthogonal > 10.0 * ours,
        "orthogonal {orthogonal} m vs ours {ours} m"
    );
}

/// The hard workloads of `bench frenet`: on a dense winding path and the
/// S-bend, trajectories through a sweep and scattered points in random order
/// give exactly the brute force's result (value and status), point by point.
#[test]
fn sweeps_on_dense_winding_paths_and_scattered_points_equal_the_brute_force() {
    use frenet::workload;
    for vertices in [workload::dense_winding(), workload::s_bend()] {
        let path = ReferencePath::new(&vertices).expect("path");
        let mut points: Vec<Point2> = workload::trajectories_along(&path, 60, 1.0, 3)
            .expect("trajectories")
            .into_iter()
            .flatten()
            .collect();
        points.extend(workload::scattered(&path, 6_000, 4).expect("scattered"));
        let mut sweep = path.sweep();
        for (k, &q) in points.iter().enumerate() {
            let got = sweep.to_frenet(q).expect("sweep");
            let want = path.to_frenet_brute_force(q).expect("brute force");
            assert_eq!(
                got,
                want,
                "point {k} ({}, {}) on a {}-vertex path",
                q.x,
                q.y,
                vertices.len()
            );
        }
    }
}
