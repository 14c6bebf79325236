//! The original Argoverse "+map" frame (argo-nt) on hand-made paths: candidate
//! ranking by lane-polygon counts, orthogonal (t, n) values, and the documented
//! non-exact inverse in the wedges.

use frenet::{Point2, ReferencePath};
use prep::candidates::CandidatePath;
use prep::{FrameMap, Projection, rank_in_lane_polygons};

fn path(points: &[(f64, f64)]) -> ReferencePath {
    let p: Vec<Point2> = points.iter().map(|&(x, y)| Point2::new(x, y)).collect();
    ReferencePath::new(&p).expect("path")
}

fn candidate(points: &[(f64, f64)]) -> CandidatePath {
    CandidatePath {
        lanes: Vec::new(),
        path: path(points),
    }
}

fn pts(v: &[(f64, f64)]) -> Vec<Point2> {
    v.iter().map(|&(x, y)| Point2::new(x, y)).collect()
}

#[test]
fn candidates_rank_by_points_inside_the_lane_polygons() {
    // A along y = 0, B along y = 3, C along y = -10; all 40 m long.
    let cands = [
        candidate(&[(0.0, 3.0), (40.0, 3.0)]),
        candidate(&[(0.0, 0.0), (40.0, 0.0)]),
        candidate(&[(0.0, -10.0), (40.0, -10.0)]),
    ];
    // Four points at y = 1 (inside A's 1.9 m half-width; 2 m from B: outside),
    // one at y = 1.5.
    let observed = pts(&[
        (5.0, 1.0),
        (10.0, 1.0),
        (15.0, 1.0),
        (20.0, 1.0),
        (25.0, 1.5),
    ]);
    let r = rank_in_lane_polygons(&cands, &observed);
    assert_eq!(r.iter().map(|x| x.index).collect::<Vec<_>>(), vec![1, 0, 2]);
    assert_eq!(
        (r[0].s1, r[1].s1, r[2].s1),
        (5.0, 1.0, 0.0),
        "counts inside"
    );
    assert!((r[0].s2 - 1.1).abs() < 1e-12, "mean |n| on A: {}", r[0].s2);
    // Equal counts: the smaller mean distance wins, then candidate order.
    let both = rank_in_lane_polygons(&cands[..2], &pts(&[(5.0, 1.5)]));
    assert_eq!(
        both[0].index, 0,
        "1.5 m from B, 1.5 m from A: tie → candidate order"
    );
    let closer = rank_in_lane_polygons(&cands[..2], &pts(&[(5.0, 1.4)]));
    assert_eq!(closer[0].index, 1, "1.4 m from A beats 1.6 m from B");
    // A point beyond the end of a path is not inside its polygon.
    let beyond = rank_in_lane_polygons(&cands[1..2], &pts(&[(45.0, 0.0)]));
    assert_eq!(beyond[0].s1, 0.0);
}

#[test]
fn orthogonal_t_n_values_and_the_inexact_inverse_in_the_wedge() {
    // An L: east 10 m, then north 10 m (a left turn at (10, 0)).
    let l = path(&[(0.0, 0.0), (10.0, 0.0), (10.0, 10.0)]);
    let frame = FrameMap::Frenet {
        path: l.clone(),
        s_offset: 2.0,
        projection: Projection::Orthogonal,
    };
    // Interior points: t = arc length of the foot − offset, n = signed distance
    // (left positive).
    let cases = [
        ((4.0, 1.5), (2.0, 1.5)),
        ((6.0, -2.0), (4.0, -2.0)),
        ((9.0, 5.0), (13.0, 1.0)),
    ];
    for ((x, y), (t, n)) in cases {
        let q = frame.to_sample(Point2::new(x, y)).expect("project");
        assert!(
            (q[0] - t).abs() < 1e-12 && (q[1] - n).abs() < 1e-12,
            "({x}, {y}) → {q:?}"
        );
        let back = frame.to_city(q).expect("inverse");
        assert!(
            back.distance(Point2::new(x, y)) < 1e-12,
            "interior points invert exactly"
        );
    }
    // In the wedge outside the corner every point projects onto the corner
    // itself: (12, −2) and (11, −1) get the same t, and the inverse (the corner
    // moved along one segment's normal) cannot return both.
    let a = frame.to_sample(Point2::new(12.0, -2.0)).expect("project");
    let b = frame.to_sample(Point2::new(11.0, -1.0)).expect("project");
    assert!(
        (a[0] - 8.0).abs() < 1e-12 && (b[0] - 8.0).abs() < 1e-12,
        "{a:?} {b:?}"
    );
    let back = frame.to_city(a).expect("inverse");
    let err = back.distance(Point2::new(12.0, -2.0));
    assert!(
        err > 0.5,
        "the wedge inverse is documented as not exact: error {err} m"
    );
    // The interpolated-normal frame (Frenét+) inverts the same point exactly.
    let exact = FrameMap::Frenet {
        path: l,
        s_offset: 2.0,
        projection: Projection::Interpolated,
    };
    let q = exact.to_sample(Point2::new(12.0, -2.0)).expect("frenet");
    assert!(
        exact
            .to_city(q)
            .expect("inverse")
            .distance(Point2::new(12.0, -2.0))
            < 1e-9
    );
}
