//! Candidate paths and S1 + S2 selection in hand-made scenes, no future leakage,
//! and the normalizers' geometry.

use std::sync::Arc;

use frenet::Point2;
use prep::{Frame, NormalizerConfig, SampleTransform, normalize};
use scene::{
    DatasetKind, LaneMap, ObjectType, RawLane, Scenario, Track, TrackCategory, TrackState,
};

fn line(from: (f64, f64), to: (f64, f64), n: usize) -> Vec<Point2> {
    (0..n)
        .map(|k| {
            let t = k as f64 / (n - 1) as f64;
            Point2::new(from.0 + t * (to.0 - from.0), from.1 + t * (to.1 - from.1))
        })
        .collect()
}

/// Arc around `centre` of radius `r` from angle `a0` to `a1` (degrees).
fn arc(centre: (f64, f64), r: f64, a0: f64, a1: f64, n: usize) -> Vec<Point2> {
    (0..n)
        .map(|k| {
            let a = (a0 + (a1 - a0) * k as f64 / (n - 1) as f64).to_radians();
            Point2::new(centre.0 + r * a.cos(), centre.1 + r * a.sin())
        })
        .collect()
}

fn lane(id: i64, centerline: Vec<Point2>, successors: &[i64], predecessors: &[i64]) -> RawLane {
    RawLane {
        successors: successors.to_vec(),
        predecessors: predecessors.to_vec(),
        ..RawLane::new(id, centerline)
    }
}

/// A scenario with one focal track of 50 positions at 10 Hz (20 observed).
fn scenario(map: LaneMap, positions: Vec<Point2>) -> Scenario {
    let states = positions
        .into_iter()
        .map(|p| {
            Some(TrackState {
                position: p,
                heading_rad: None,
                velocity_mps: None,
            })
        })
        .collect();
    Scenario {
        id: "hand-made".into(),
        dataset: DatasetKind::Av1,
        city: "TEST".into(),
        source_file: "hand-made.csv".into(),
        timestamps_s: (0..50).map(|k| k as f64 * 0.1).collect(),
        step_hz: 10.0,
        obs_steps: 20,
        pred_steps: 30,
        tracks: vec![Track {
            id: "agent".into(),
            object_type: ObjectType::Vehicle,
            category: TrackCategory::Focal,
            states,
        }],
        focal: 0,
        map: Some(Arc::new(map)),
    }
}

fn selected_lanes(s: &Scenario) -> Vec<i64> {
    let sample = normalize(s, &NormalizerConfig::default()).expect("normalize");
    match sample.transform {
        SampleTransform::Frenet {
            path_lanes,
            fallback,
            ..
        } => {
            assert!(!fallback);
            path_lanes[0].clone()
        }
        SampleTransform::Cartesian { .. } => panic!("frenet expected"),
    }
}

/// Two eastbound lanes 3.5 m apart, each three 60 m lanes long.
fn parallel_lanes() -> LaneMap {
    let mut lanes = Vec::new();
    for (base, y) in [(10, 0.0), (20, 3.5)] {
        for k in 0..3 {
            let x0 = -60.0 + 60.0 * k as f64;
            let succ: Vec<i64> = if k < 2 { vec![base + k + 1] } else { vec![] };
            let pred: Vec<i64> = if k > 0 { vec![base + k - 1] } else { vec![] };
            lanes.push(lane(
                base + k,
                line((x0, y), (x0 + 60.0, y), 31),
                &succ,
                &pred,
            ));
        }
    }
    LaneMap::new("TEST", lanes).expect("map")
}

fn drive(y: f64, x0: f64, speed: f64) -> Vec<Point2> {
    (0..50)
        .map(|k| Point2::new(x0 + speed * 0.1 * k as f64, y))
        .collect()
}

#[test]
fn parallel_lanes_pick_the_lane_the_agent_is_on() {
    assert_eq!(
        selected_lanes(&scenario(parallel_lanes(), drive(3.3, -10.0, 10.0))),
        vec![20, 21, 22]
    );
    assert_eq!(
        selected_lanes(&scenario(parallel_lanes(), drive(0.4, -10.0, 10.0))),
        vec![10, 11, 12]
    );
    // Halfway between, leaning right: still deterministic, the nearer lane.
    assert_eq!(
        selected_lanes(&scenario(parallel_lanes(), drive(1.6, -10.0, 10.0))),
        vec![10, 11, 12]
    );
}

/// A fork: approach lane 1 (x from -60 to 0), then 2 straight east, or 3 bending
/// left (radius 40 m) to the north-east.
fn fork() -> LaneMap {
    LaneMap::new(
        "TEST",
        vec![
            lane(1, line((-60.0, 0.0), (0.0, 0.0), 31), &[2, 3], &[]),
            lane(2, line((0.0, 0.0), (80.0, 0.0), 41), &[], &[1]),
            lane(3, arc((0.0, 40.0), 40.0, -90.0, -30.0, 31), &[], &[1]),
        ],
    )
    .expect("map")
}

#[test]
fn fork_picks_the_branch_the_agent_took() {
    // The agent follows the left branch: its observed points bend away.
    let branch: Vec<Point2> = (0..50)
        .map(|k| {
            let a = (-90.0 + 1.2 * k as f64).to_radians();
            Point2::new(40.0 * a.cos(), 40.0 + 40.0 * a.sin())
        })
        .collect();
    assert_eq!(selected_lanes(&scenario(fork(), branch)), vec![1, 3]);
    // The agent continues straight past the fork.
    assert_eq!(
        selected_lanes(&scenario(fork(), drive(0.1, 5.0, 8.0))),
        vec![1, 2]
    );
}

/// An intersection: approach 1 from the west ending at (0, 0); connectors 2 (left,
/// to the north), 3 (straight), 4 (right, to the south); exits 5, 6, 7.
fn intersection() -> LaneMap {
    let turn = |id, succ, is_left: bool| {
        let (centre, a0, a1) = if is_left {
            ((0.0, 12.0), -90.0, 0.0)
        } else {
            ((0.0, -12.0), 90.0, 0.0)
        };
        RawLane {
            is_intersection: true,
            turn_direction: if is_left {
                scene::TurnDirection::Left
            } else {
                scene::TurnDirection::Right
            },
            ..lane(id, arc(centre, 12.0, a0, a1, 16), &[succ], &[1])
        }
    };
    LaneMap::new(
        "TEST",
        vec![
            lane(1, line((-80.0, 0.0), (0.0, 0.0), 41), &[2, 3, 4], &[]),
            turn(2, 5, true),
            RawLane {
                is_intersection: true,
                ..lane(3, line((0.0, 0.0), (24.0, 0.0), 13), &[6], &[1])
            },
            turn(4, 7, false),
            lane(5, line((12.0, 12.0), (12.0, 112.0), 51), &[], &[2]),
            lane(6, line((24.0, 0.0), (124.0, 0.0), 51), &[], &[3]),
            lane(7, line((12.0, -12.0), (12.0, -112.0), 51), &[], &[4]),
        ],
    )
    .expect("map")
}

#[test]
fn intersection_with_three_connectors() {
    let map = intersection();
    // Approaching at 8 m/s, observed up to 2 m before the stop line: three candidates,
    // one per connector, in lane order.
    let approach = drive(0.0, -17.2, 8.0);
    let s = scenario(intersection(), approach.clone());
    let observed: Vec<Point2> = approach[..20].to_vec();
    let c = prep::candidate_paths(
        s.map.as_ref().expect("map"),
        &observed,
        0.1,
        3.0,
        &Default::default(),
    );
    let ids: Vec<Vec<i64>> = c
        .paths
        .iter()
        .map(|p| p.lanes.iter().map(|&i| map.lane(i).id).collect())
        .collect();
    assert_eq!(ids, vec![vec![1, 2, 5], vec![1, 3, 6], vec![1, 4, 7]]);
    // Already 40° into the right turn (observed along the arc from 90° to 50°):
    // the right connector wins.
    let turning: Vec<Point2> = (0..50)
        .map(|k| {
            let a = (90.0 - 40.0 * (k as f64 / 19.0)).to_radians();
            Point2::new(12.0 * a.cos(), -12.0 + 12.0 * a.sin())
        })
        .collect();
    assert_eq!(
        selected_lanes(&scenario(intersection(), turning)),
        vec![1, 4, 7]
    );
}

#[test]
fn no_future_data_reaches_the_selector() {
    // Straight past the fork in the observed part; the future veers onto the branch.
    let mut track = drive(0.0, -30.0, 8.0);
    let honest = normalize(
        &scenario(fork(), track.clone()),
        &NormalizerConfig::default(),
    )
    .expect("normalize");
    for (k, p) in track.iter_mut().enumerate().skip(20) {
        *p = Point2::new(p.x + 3.0 * k as f64, p.y + 5.0 * (k - 19) as f64);
    }
    let perturbed =
        normalize(&scenario(fork(), track), &NormalizerConfig::default()).expect("normalize");
    assert_eq!(
        honest.transform, perturbed.transform,
        "the reference paths and scores must not change"
    );
    assert_eq!(honest.focal_history, perturbed.focal_history);
    assert_ne!(honest.focal_future, perturbed.focal_future);
}

#[test]
fn frenet_on_a_straight_path_is_a_rigid_transform_of_cartesian() {
    let s = scenario(parallel_lanes(), drive(0.7, -20.0, 9.0));
    let cart = normalize(
        &s,
        &NormalizerConfig {
            frame: Frame::Cartesian,
            ..Default::default()
        },
    )
    .expect("cartesian");
    let fren = normalize(&s, &NormalizerConfig::default()).expect("frenet");
    // Cartesian: origin at the last observed point, x along the heading (east).
    // Frenet: s from the first observed point's projection, d to the left (north).
    // So frenet = cartesian + (observed length, 0.7 − lane y) with no rotation.
    let offset = [9.0 * 0.1 * 19.0, 0.7];
    let pairs = cart
        .focal_history
        .iter()
        .chain(cart.focal_future.as_ref().expect("future"))
        .zip(
            fren.focal_history
                .iter()
                .chain(fren.focal_future.as_ref().expect("future")),
        );
    for (c, f) in pairs {
        assert!((c[0] + offset[0] - f[0]).abs() < 1e-4, "{c:?} vs {f:?}");
        assert!((c[1] + offset[1] - f[1]).abs() < 1e-4, "{c:?} vs {f:?}");
    }
    assert_eq!(cart.lane_vectors.len(), fren.lane_vectors.len());
    for (c, f) in cart.lane_vectors.iter().zip(&fren.lane_vectors) {
        for k in 0..4 {
            assert!((c[k] + offset[k % 2] - f[k]).abs() < 1e-4, "{c:?} vs {f:?}");
        }
    }
}

#[test]
fn denormalize_inverts_normalize_in_both_frames() {
    let curve: Vec<Point2> = (0..50)
        .map(|k| {
            let a = (-90.0 + 1.0 * k as f64).to_radians();
            Point2::new(40.0 * a.cos() + 0.3, 40.0 + 40.0 * a.sin())
        })
        .collect();
    for frame in [Frame::Cartesian, Frame::Frenet] {
        let s = scenario(fork(), curve.clone());
        let sample = normalize(
            &s,
            &NormalizerConfig {
                frame,
                ..Default::default()
            },
        )
        .expect("normalize");
        let back = sample
            .denormalize(&[sample.focal_future.clone().expect("future")])
            .expect("back");
        for (p, q) in back[0].iter().zip(&curve[20..]) {
            assert!(p.distance(*q) < 1e-4, "{frame:?}: {p:?} vs {q:?}");
        }
    }
}

#[test]
fn no_map_falls_back_to_a_straight_path_along_the_heading() {
    let mut s = scenario(parallel_lanes(), drive(0.5, 0.0, 10.0));
    s.map = None;
    let sample = normalize(&s, &NormalizerConfig::default()).expect("normalize");
    assert!(matches!(
        sample.transform,
        SampleTransform::Frenet { fallback: true, .. }
    ));
    let f = sample.focal_future.expect("future");
    assert!(
        f.iter().all(|p| p[1].abs() < 1e-4),
        "d = 0 along the heading"
    );
    assert!((f[29][0] - 10.0 * 0.1 * 49.0).abs() < 1e-3, "{:?}", f[29]);
}

#[test]
fn normalizer_configs_are_checked_with_hard_search_bounds() {
    let base = prep::NormalizerConfig::default();
    assert!(base.check().is_ok());
    let cases: Vec<(prep::NormalizerConfig, &str)> = vec![
        (
            prep::NormalizerConfig {
                top_k: 0,
                ..base.clone()
            },
            "top_k",
        ),
        (
            prep::NormalizerConfig {
                lane_radius_m: f64::NAN,
                ..base.clone()
            },
            "lane_radius_m",
        ),
        (
            prep::NormalizerConfig {
                neighbour_radius_m: -1.0,
                ..base.clone()
            },
            "neighbour_radius_m",
        ),
        (
            prep::NormalizerConfig {
                candidates: prep::CandidateConfig {
                    max_per_seed: 1_000_000,
                    ..base.candidates.clone()
                },
                ..base.clone()
            },
            "candidates.max_per_seed",
        ),
        (
            prep::NormalizerConfig {
                candidates: prep::CandidateConfig {
                    max_depth: 0,
                    ..base.candidates.clone()
                },
                ..base.clone()
            },
            "candidates.max_depth",
        ),
        (
            prep::NormalizerConfig {
                candidates: prep::CandidateConfig {
                    seed_radius_m: f64::INFINITY,
                    ..base.candidates.clone()
                },
                ..base.clone()
            },
            "candidates.seed_radius_m",
        ),
    ];
    for (config, field) in cases {
        let err = config.check().expect_err(field).to_string();
        assert!(err.contains(field), "{err} does not name {field}");
    }
}

#[test]
fn a_search_that_hits_its_bound_says_so() {
    // Approach lane 1, then a fork into 2 and 3: two forward branches.
    let map = fork();
    let observed: Vec<Point2> = drive(0.1, -40.0, 8.0).into_iter().take(20).collect();
    let wide = prep::CandidateConfig::default();
    let c = prep::candidate_paths(&map, &observed, 0.1, 3.0, &wide);
    assert_eq!(
        (c.paths.len(), c.capped_seeds),
        (2, 0),
        "both branches, no cap"
    );
    let narrow = prep::CandidateConfig {
        max_per_seed: 1,
        ..wide
    };
    let c = prep::candidate_paths(&map, &observed, 0.1, 3.0, &narrow);
    assert_eq!(
        (c.paths.len(), c.capped_seeds),
        (1, 1),
        "one branch kept, the cap reported"
    );
}

/// Before the fork at 15 m/s from x = −45 (observed part on lane 1 only); then
/// straight on lane 2, or onto the left branch, lane 3.
fn through_fork(turn: bool) -> Vec<Point2> {
    (0..50)
        .map(|k| {
            let u = -45.0 + 1.5 * k as f64;
            if u <= 0.0 || !turn {
                Point2::new(u, 0.0)
            } else {
                let a = -std::f64::consts::FRAC_PI_2 + u / 40.0;
                Point2::new(40.0 * a.cos(), 40.0 + 40.0 * a.sin())
            }
        })
        .collect()
}

#[test]
fn diagnosis_of_a_fork_sees_the_tie_and_which_future_leaves_the_selection() {
    use prep::diagnose::diagnose;
    let config = NormalizerConfig::default();
    let straight = diagnose(
        &scenario(fork(), through_fork(false)),
        &config.candidates,
        6,
    )
    .expect("diagnosed");
    let turn =
        diagnose(&scenario(fork(), through_fork(true)), &config.candidates, 6).expect("diagnosed");
    for d in [&straight, &turn] {
        assert_eq!(d.candidates, 2, "{d:?}");
        // Both paths share every observed lane: S1 + S2 cannot tell them apart.
        assert!(d.tie_exact && d.tie_within, "{d:?}");
        assert!(d.route_in_top_k && d.route_in_candidates, "{d:?}");
    }
    // The oracle sees the future; the honest selection does not, so it is the
    // same path for both futures and exactly one of them leaves it.
    assert_ne!(straight.frenet_leaves, turn.frenet_leaves);
    assert_ne!(straight.frenet_is_oracle, turn.frenet_is_oracle);
    assert_eq!(straight.frenet_is_oracle, !straight.frenet_leaves);
    // The kinematic tie-break continues the straight observed motion.
    assert!(straight.tie_break_is_oracle && !straight.tie_break_leaves);
    assert!(!turn.tie_break_is_oracle && turn.tie_break_leaves);
    assert!(turn.frenet_final_offset_m > 3.0 || straight.frenet_final_offset_m > 3.0);
}

fn lanes_in(s: &Scenario, frame: Frame) -> Vec<Vec<i64>> {
    let config = NormalizerConfig {
        frame,
        ..Default::default()
    };
    match normalize(s, &config).expect("normalize").transform {
        SampleTransform::Frenet { path_lanes, .. } => path_lanes,
        SampleTransform::Cartesian { .. } => panic!("a lane frame expected"),
    }
}

#[test]
fn frenet_shared_follows_only_the_lanes_tied_paths_share() {
    // Before the fork both branches score the same: Frenét+ commits to the
    // first in candidate order, frenet-shared to the approach lane they share.
    let s = scenario(fork(), through_fork(true));
    let frenet = lanes_in(&s, Frame::Frenet);
    let shared = lanes_in(&s, Frame::FrenetShared);
    assert_eq!(frenet.len(), 2);
    assert_eq!(shared[0], vec![1], "{shared:?}");
    assert_eq!(&shared[1..], &frenet[..], "then the ranked candidates");
    // The future runs past the shared lane: the sample holds it along the
    // straight extension, and denormalizing gives the city positions back.
    let config = NormalizerConfig {
        frame: Frame::FrenetShared,
        ..Default::default()
    };
    let sample = normalize(&s, &config).expect("normalize");
    let future = sample.focal_future.clone().expect("future");
    let back = sample.denormalize(&[future]).expect("denormalize");
    for (p, q) in back[0].iter().zip(&through_fork(true)[20..]) {
        assert!(p.distance(*q) < 1e-3, "{p:?} vs {q:?}");
    }
    // Without a tie both frames are the same.
    let s = scenario(parallel_lanes(), drive(3.3, -10.0, 10.0));
    assert_eq!(
        lanes_in(&s, Frame::Frenet),
        lanes_in(&s, Frame::FrenetShared)
    );
    assert_eq!(Frame::from_name("frenet-shared"), Some(Frame::FrenetShared));
}

#[test]
fn a_reframed_sample_is_the_same_scene_along_another_path() {
    let s = scenario(fork(), through_fork(true));
    let sample = normalize(&s, &NormalizerConfig::default()).expect("normalize");
    assert_eq!(sample.path_count(), 2);
    let other = sample.reframed(1).expect("reframed");
    let city = |x: &prep::Sample, q: &[[f32; 2]]| {
        x.denormalize(&[q.to_vec()]).expect("denormalize").remove(0)
    };
    // The same city positions, different sample coordinates past the fork.
    let (f0, f1) = (
        sample.focal_future.clone().expect("future"),
        other.focal_future.clone().expect("future"),
    );
    for (a, b) in city(&sample, &f0).iter().zip(city(&other, &f1)) {
        assert!(a.distance(b) < 1e-3, "{a:?} vs {b:?}");
    }
    assert!(f0.iter().zip(&f1).any(|(a, b)| (a[1] - b[1]).abs() > 1.0));
    for (a, b) in city(&sample, &sample.focal_history)
        .iter()
        .zip(city(&other, &other.focal_history))
    {
        assert!(a.distance(b) < 1e-3);
    }
    // Path 1 of the original is path 0 of the reframed sample, and back.
    let back = other.reframed(1).expect("back");
    for (a, b) in back.focal_future.expect("future").iter().zip(&f0) {
        assert!((a[0] - b[0]).abs() < 1e-3 && (a[1] - b[1]).abs() < 1e-3);
    }
    assert!(sample.reframed(2).is_err());
    assert_eq!(sample.reframed(0).expect("same"), sample);
}

/// A roundabout: approach lane 1 from the west to (0, −12), then four quarter
/// lanes 10 → 11 → 12 → 13 → 10 counter-clockwise around (0, 0), radius 12 m.
fn ring() -> LaneMap {
    let quarter = |id, a0: f64, next, prev| {
        lane(
            id,
            arc((0.0, 0.0), 12.0, a0, a0 + 90.0, 19),
            &[next],
            &[prev],
        )
    };
    LaneMap::new(
        "TEST",
        vec![
            lane(1, line((-60.0, -12.0), (0.0, -12.0), 31), &[10], &[]),
            quarter(10, -90.0, 11, 13),
            quarter(11, 0.0, 12, 10),
            quarter(12, 90.0, 13, 11),
            quarter(13, 180.0, 10, 12),
        ],
    )
    .expect("map")
}

#[test]
fn a_path_around_a_ring_is_cut_before_it_meets_itself() {
    let map = ring();
    let observed: Vec<Point2> = drive(-12.0, -40.0, 8.0).into_iter().take(20).collect();
    let c = prep::candidate_paths(&map, &observed, 0.1, 3.0, &prep::CandidateConfig::default());
    assert_eq!(c.paths.len(), 1, "one way around");
    let path = &c.paths[0].path;
    assert_eq!(
        c.paths[0].lanes,
        vec![0, 1, 2, 3],
        "lane indices, in map order: the last quarter is cut off"
    );
    // The whole loop is 60 + 75.4 m. The ring comes within 3 m of the approach
    // lane 8.5 m before it closes, and the straight extension from any point
    // past about 110° (200° around) crosses the approach lane: it ends there.
    let ring_m = 2.0 * std::f64::consts::PI * 12.0;
    let around = (path.length_m() - 60.0) / ring_m * 360.0;
    assert!((190.0..205.0).contains(&around), "{around}° around");
    // A track along the approach, 1 m inside it, then around the ring to the
    // path's end projects without a jump in s. On the uncut loop it jumps: near
    // (0, −12) the loop's end is closer than the approach lane.
    let track: Vec<Point2> = drive(-11.0, -30.0, 8.0)
        .into_iter()
        .take(35)
        .chain(arc((0.0, 0.0), 11.0, -90.0, 105.0, 40))
        .collect();
    assert!(!prep::diagnose::track_jumps(path, &track));
    let full = frenet::ReferencePath::new(&prep::candidates::polyline(&map, &[0, 1, 2, 3, 4]))
        .expect("full loop");
    assert!(
        prep::diagnose::track_jumps(&full, &track),
        "the uncut loop is the case that jumps"
    );
}

#[test]
fn cut_loop_leaves_curves_and_hairpins_alone() {
    // A hairpin of radius 5 m: its legs are 10 m apart.
    let hairpin: Vec<Point2> = line((-40.0, -5.0), (0.0, -5.0), 21)
        .into_iter()
        .chain(arc((0.0, 0.0), 5.0, -90.0, 90.0, 19).into_iter().skip(1))
        .chain(line((0.0, 5.0), (-40.0, 5.0), 21).into_iter().skip(1))
        .collect();
    let mut points = hairpin.clone();
    assert_eq!(prep::candidates::cut_loop(&mut points, 0.0), None);
    assert_eq!(points, hairpin);
    // A figure of eight crosses itself. It ends before the crossing (at 130.7 +
    // 15 m), where its straight extension still misses the first leg: around
    // 206° of the 270° arc; the cut polyline does not come back.
    let eight: Vec<Point2> = line((0.0, -30.0), (0.0, 30.0), 31)
        .into_iter()
        .chain(arc((-15.0, 30.0), 15.0, 0.0, 270.0, 40).into_iter().skip(1))
        .chain(line((-15.0, 15.0), (30.0, 15.0), 46).into_iter().skip(1))
        .collect();
    let mut points = eight.clone();
    let cut = prep::candidates::cut_loop(&mut points, 10.0).expect("crosses itself");
    assert!((60.0 + 50.0..60.0 + 58.0).contains(&cut), "{cut}");
    assert_eq!(prep::candidates::cut_loop(&mut points, 10.0), None);
    // Nothing behind the agent is cut.
    let mut points = eight.clone();
    assert_eq!(prep::candidates::cut_loop(&mut points, 150.0), None);
}
