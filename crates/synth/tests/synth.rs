//! The synthetic benchmark: determinism, coverage of every family, lane-graph
//! consistency, lane keeping, no overlapping vehicles, and the round trip through
//! the Argoverse 1 readers.

use std::path::Path;

use common::SplitMix64;
use frenet::Point2;
use scene::DatasetKind;
use scene::dataset::{self, ReadOptions};
use synth::road;
use synth::traffic::{self, VEHICLE_LENGTH_M, VEHICLE_WIDTH_M};
use synth::{Family, SynthConfig};

fn files_of(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for sub in ["data", "map_files"] {
        let mut entries: Vec<_> = std::fs::read_dir(dir.join(sub))
            .expect("dir")
            .map(|e| e.expect("entry").path())
            .collect();
        entries.sort();
        for p in entries {
            out.push((
                format!("{sub}/{}", p.file_name().expect("name").to_string_lossy()),
                std::fs::read(&p).expect("read"),
            ));
        }
    }
    out.push((
        "synth.json".into(),
        std::fs::read(dir.join("synth.json")).expect("json"),
    ));
    out
}

fn config(scenarios: usize, seed: u64) -> SynthConfig {
    SynthConfig {
        scenarios,
        seed,
        ..SynthConfig::default()
    }
}

#[test]
fn same_seed_same_bytes_different_seed_different_scenes() {
    let (a, b, c) = (
        tempfile::tempdir().expect("a"),
        tempfile::tempdir().expect("b"),
        tempfile::tempdir().expect("c"),
    );
    synth::write_dataset(a.path(), &config(120, 7), false).expect("a");
    synth::write_dataset(b.path(), &config(120, 7), false).expect("b");
    synth::write_dataset(c.path(), &config(120, 8), false).expect("c");
    let (fa, fb, fc) = (files_of(a.path()), files_of(b.path()), files_of(c.path()));
    assert_eq!(fa.len(), fb.len());
    for (x, y) in fa.iter().zip(&fb) {
        assert_eq!(x.0, y.0);
        assert!(
            x.1 == y.1,
            "{} differs between two runs with the same seed",
            x.0
        );
    }
    let data = |f: &[(String, Vec<u8>)]| {
        f.iter()
            .filter(|x| x.0.starts_with("data/"))
            .map(|x| x.1.clone())
            .collect::<Vec<_>>()
    };
    let (da, dc) = (data(&fa), data(&fc));
    assert_eq!(da.len(), 120);
    assert!(
        da.iter().zip(&dc).all(|(x, y)| x != y),
        "another seed gives other scenes"
    );
}

#[test]
fn every_family_appears_and_round_trips_through_the_readers() {
    let dir = tempfile::tempdir().expect("dir");
    let report = synth::write_dataset(dir.path(), &config(300, 3), false).expect("synth");
    assert_eq!(report.scenarios, 300);
    for f in Family::ALL {
        let c = report.families[f.name()];
        assert!(
            c.networks > 0 && c.scenarios > 0,
            "{} missing: {c:?}",
            f.name()
        );
    }
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("synth.json")).expect("json"))
            .expect("parse");
    assert_eq!(json["seed"], 3);
    assert_eq!(json["scenarios"], 300);

    let maps = scene::av1::MapSet::load_dir(&dir.path().join("map_files")).expect("maps");
    assert_eq!(maps.len(), report.networks);
    let files = dataset::list_files(&dir.path().join("data"), DatasetKind::Av1).expect("list");
    assert_eq!(files.len(), 300);
    let read = ReadOptions {
        maps: Some(maps),
        ..Default::default()
    };
    let seen = std::sync::Mutex::new(Vec::new());
    let failures = dataset::for_each_file(&files, DatasetKind::Av1, &read, false, |_, s| {
        seen.lock().expect("lock").extend(s);
    });
    assert!(failures.is_empty(), "{failures:?}");
    let scenarios = seen.into_inner().expect("lock");
    for s in &scenarios {
        assert_eq!(s.steps(), 50);
        assert!(s.has_future());
        assert!(
            s.tracks
                .iter()
                .any(|t| t.category == scene::TrackCategory::Av)
        );
        let map = s.map.as_ref().expect("map");
        // The agent drives on the lanes: every position within 1.5 lane widths of a lane.
        for t in 0..50 {
            let p = s.focal_track().position(t).expect("agent");
            assert!(
                !map.lanes_within(p, 6.0).is_empty(),
                "{}: agent off the map at step {t}",
                s.id
            );
        }
        // Stamps increase, about 0.1 s apart (a lagging recorder: up to 0.6 s).
        assert!(
            s.timestamps_s
                .windows(2)
                .all(|w| w[1] - w[0] > 0.019 && w[1] - w[0] < 0.61),
            "{}: {:?}",
            s.id,
            s.timestamps_s
        );
    }
}

#[test]
fn lane_graphs_are_consistent() {
    for family in Family::ALL {
        for seed in 0..6 {
            let net = road::generate(family, &mut SplitMix64::new(seed * 31 + 5));
            assert!(!net.lanes.is_empty());
            for (i, lane) in net.lanes.iter().enumerate() {
                assert!(lane.points.len() >= 2, "{family:?}: lane {i} too short");
                for w in lane.points.windows(2) {
                    let d = w[0].distance(w[1]);
                    assert!(d > 0.2 && d < 3.0, "{family:?}: lane {i} point spacing {d}");
                }
                for &s in &lane.successors {
                    let gap = lane.points[lane.points.len() - 1].distance(net.lanes[s].points[0]);
                    assert!(
                        gap < 0.01,
                        "{family:?} seed {seed}: lane {i} -> {s} gap {gap} m"
                    );
                    assert!(net.lanes[s].predecessors.contains(&i));
                }
                for &p in &lane.predecessors {
                    assert!(net.lanes[p].successors.contains(&i));
                }
                if let Some(l) = lane.left {
                    assert_eq!(
                        net.lanes[l].right,
                        Some(i),
                        "{family:?}: left/right not symmetric"
                    );
                }
                if let Some(r) = lane.right {
                    assert_eq!(
                        net.lanes[r].left,
                        Some(i),
                        "{family:?}: right/left not symmetric"
                    );
                }
            }
            assert!(
                net.lanes.iter().any(|l| l.feature),
                "{family:?}: no feature lane"
            );
        }
    }
}

/// Whether two vehicles (centre, heading) overlap, by the separating axis test.
fn overlap(a: (Point2, f64), b: (Point2, f64)) -> bool {
    let size = (VEHICLE_LENGTH_M, VEHICLE_WIDTH_M);
    boxes_overlap(a, size, b, size)
}

/// Whether two boxes (centre, heading; length, width in metres) overlap.
fn boxes_overlap(
    a: (Point2, f64),
    size_a: (f64, f64),
    b: (Point2, f64),
    size_b: (f64, f64),
) -> bool {
    let corners = |(c, h): (Point2, f64), size: (f64, f64)| -> Vec<Point2> {
        let (hx, hy) = (h.cos(), h.sin());
        let (l, w) = (size.0 / 2.0, size.1 / 2.0);
        [(l, w), (l, -w), (-l, -w), (-l, w)]
            .iter()
            .map(|&(u, v)| Point2::new(c.x + u * hx - v * hy, c.y + u * hy + v * hx))
            .collect()
    };
    let (ca, cb) = (corners(a, size_a), corners(b, size_b));
    for h in [
        a.1,
        a.1 + std::f64::consts::FRAC_PI_2,
        b.1,
        b.1 + std::f64::consts::FRAC_PI_2,
    ] {
        let axis = (h.cos(), h.sin());
        let proj = |pts: &[Point2]| {
            pts.iter()
                .map(|p| p.x * axis.0 + p.y * axis.1)
                .fold((f64::MAX, f64::MIN), |m, x| (m.0.min(x), m.1.max(x)))
        };
        let (pa, pb) = (proj(&ca), proj(&cb));
        if pa.1 < pb.0 || pb.1 < pa.0 {
            return false;
        }
    }
    true
}

fn distance_to(points: &[Point2], p: Point2) -> f64 {
    points
        .windows(2)
        .map(|w| {
            let (ex, ey) = (w[1].x - w[0].x, w[1].y - w[0].y);
            let t =
                (((p.x - w[0].x) * ex + (p.y - w[0].y) * ey) / (ex * ex + ey * ey)).clamp(0.0, 1.0);
            p.distance(Point2::new(w[0].x + t * ex, w[0].y + t * ey))
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn vehicles_keep_their_lanes_and_never_overlap() {
    const SEEDS: u64 = 6;
    let mut lane_changes = 0;
    for family in Family::ALL {
        for seed in 0..SEEDS {
            let mut rng = SplitMix64::new(seed * 7 + 1);
            let net = road::generate(family, &mut rng);
            let rec = traffic::simulate(&net, 600, &mut rng);
            assert!(
                rec.tracks.len() > 3,
                "{family:?}: hardly any traffic ({})",
                rec.tracks.len()
            );
            for track in &rec.tracks {
                let mut changing = false;
                for pose in track.iter().flatten() {
                    let off = distance_to(&net.lanes[pose.lane].points, pose.position);
                    if pose.offset_m == 0.0 {
                        assert!(
                            off < 1e-6,
                            "{family:?}: {off} m off lane {} outside a lane change",
                            pose.lane
                        );
                    } else {
                        assert!(pose.offset_m.abs() <= net.lane_width_m + 1e-9);
                        if !changing {
                            lane_changes += 1;
                        }
                    }
                    changing = pose.offset_m != 0.0;
                }
            }
            for step in 0..rec.steps {
                let here: Vec<(Point2, f64)> = rec
                    .tracks
                    .iter()
                    .filter_map(|t| t[step].map(|p| (p.position, p.heading_rad)))
                    .collect();
                let poses: Vec<traffic::Pose> = rec.tracks.iter().filter_map(|t| t[step]).collect();
                for i in 0..here.len() {
                    for j in i + 1..here.len() {
                        assert!(
                            !overlap(here[i], here[j]),
                            "{family:?} seed {seed} step {step}: vehicles {:?} and {:?} overlap (lanes {:?} / {:?})",
                            poses[i],
                            poses[j],
                            net.lanes[poses[i].lane].predecessors,
                            net.lanes[poses[j].lane].predecessors
                        );
                    }
                }
            }
        }
    }
    assert!(lane_changes > 0, "no lane change happened anywhere");
}

#[test]
fn road_users_appear_where_expected_and_never_touch_a_vehicle() {
    use synth::users::{self, CYCLIST_SIZE_M, PEDESTRIAN_SIZE_M, UserKind};
    let vehicle = (VEHICLE_LENGTH_M, VEHICLE_WIDTH_M);
    let mut seen = std::collections::BTreeMap::new();
    let mut crossings = 0;
    for family in Family::ALL {
        for seed in 0..4u64 {
            let mut rng = SplitMix64::new(seed * 13 + 5);
            let net = road::generate(family, &mut rng);
            let rec = traffic::simulate(&net, 650, &mut rng);
            let others = users::road_users(&net, &rec, &users::RoadUsers::default(), &mut rng);
            for u in &others {
                *seen
                    .entry((family.name(), format!("{:?}", u.kind)))
                    .or_insert(0) += 1;
                let size = match u.kind {
                    UserKind::Pedestrian => (PEDESTRIAN_SIZE_M, PEDESTRIAN_SIZE_M),
                    UserKind::Cyclist => CYCLIST_SIZE_M,
                    UserKind::Parked => vehicle,
                };
                let mut on_road = false;
                for (k, pose) in u.poses.iter().enumerate() {
                    let Some(pose) = *pose else { continue };
                    // Pedestrians are on the road only on a crosswalk.
                    if u.kind == UserKind::Pedestrian {
                        let near_lane = net
                            .lanes
                            .iter()
                            .any(|l| distance_to(&l.points, pose.0) < net.lane_width_m / 2.0);
                        if near_lane && !on_road {
                            crossings += 1;
                        }
                        on_road = near_lane;
                    }
                    for t in &rec.tracks {
                        if let Some(v) = t[k] {
                            assert!(
                                !boxes_overlap((v.position, v.heading_rad), vehicle, pose, size),
                                "{family:?} seed {seed} step {k}: {:?} at {:?} overlaps a vehicle at {:?}",
                                u.kind,
                                pose.0,
                                v.position
                            );
                        }
                    }
                }
            }
        }
    }
    for (family, kinds) in [
        ("four-way", &["Pedestrian"][..]),
        ("t-junction", &["Pedestrian"]),
        ("roundabout", &["Pedestrian"]),
        ("straight", &["Cyclist", "Parked"]),
        ("gentle-curve", &["Cyclist", "Parked"]),
        ("s-bend", &["Cyclist", "Parked"]),
    ] {
        for kind in kinds {
            assert!(
                seen.get(&(family, (*kind).to_string()))
                    .copied()
                    .unwrap_or(0)
                    > 0,
                "no {kind} on {family}: {seen:?}"
            );
        }
    }
    assert!(crossings > 15, "pedestrians hardly ever cross: {crossings}");
}
