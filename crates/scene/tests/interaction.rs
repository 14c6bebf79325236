//! Lanelet2 maps and INTERACTION track files: hand-made maps (a straight two-lane
//! road, a merge, a four-arm roundabout with split ring lanelets) written from the
//! format, the projection against PROJ, the real Lanelet2 example map, and the
//! bad-input cases.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use scene::commonroad::WindowOptions;
use scene::dataset::{self, ReadOptions};
use scene::interaction;
use scene::lanelet2::{GeoOrigin, REVERSED_ID_OFFSET, UtmProjector, read_map};
use scene::{DatasetKind, ErrorKind, LaneMap, Location, ObjectType, Point2, TrackCategory};

/// Degrees per metre near (0, 0), close enough to place hand-made nodes; tests
/// compare the reader's positions with the projector's, never with these.
const DEG_PER_M_LAT: f64 = 1.0 / 110_574.0;
const DEG_PER_M_LON: f64 = 1.0 / 111_320.0;

/// A Lanelet2 OSM file under construction, nodes placed in local metres.
#[derive(Default)]
struct Osm {
    nodes: Vec<(i64, f64, f64)>,
    ways: Vec<(i64, Vec<i64>, &'static str)>,
    relations: Vec<String>,
    next: i64,
}

impl Osm {
    fn node(&mut self, x: f64, y: f64) -> i64 {
        self.next += 1;
        self.nodes
            .push((self.next, y * DEG_PER_M_LAT, x * DEG_PER_M_LON));
        self.next
    }
    fn nodes<const N: usize>(&mut self, points: [(f64, f64); N]) -> Vec<i64> {
        points.iter().map(|&(x, y)| self.node(x, y)).collect()
    }
    fn way(&mut self, id: i64, nodes: Vec<i64>, kind: &'static str) -> i64 {
        self.ways.push((id, nodes, kind));
        id
    }
    fn line(&mut self, id: i64, points: &[(f64, f64)]) -> i64 {
        let nodes = points.iter().map(|&(x, y)| self.node(x, y)).collect();
        self.way(id, nodes, "line_thin")
    }
    fn lanelet(&mut self, id: i64, left: i64, right: i64, extra: &str) {
        self.relations.push(format!(
            "  <relation id='{id}'>\n    <member type='way' ref='{left}' role='left'/>\n    <member type='way' ref='{right}' role='right'/>\n    <tag k='type' v='lanelet'/>\n    <tag k='subtype' v='road'/>\n{extra}  </relation>\n"
        ));
    }
    fn nodes_of(&self, way: i64) -> Vec<i64> {
        self.ways
            .iter()
            .find(|w| w.0 == way)
            .map(|w| w.1.clone())
            .unwrap_or_default()
    }
    fn write(&self, path: &Path) {
        let mut s = String::from(
            "<?xml version='1.0' encoding='UTF-8'?>\n<osm version='0.6' generator='frenetshift-test'>\n",
        );
        for (id, lat, lon) in &self.nodes {
            let _ = writeln!(
                s,
                "  <node id='{id}' visible='true' version='1' lat='{lat:.11}' lon='{lon:.11}'/>"
            );
        }
        for (id, nodes, kind) in &self.ways {
            let _ = writeln!(s, "  <way id='{id}' visible='true' version='1'>");
            for n in nodes {
                let _ = writeln!(s, "    <nd ref='{n}'/>");
            }
            let _ = writeln!(s, "    <tag k='type' v='{kind}'/>\n  </way>");
        }
        for r in &self.relations {
            s.push_str(r);
        }
        s.push_str("</osm>\n");
        std::fs::write(path, s).expect("write map");
    }
}

fn lane(map: &LaneMap, id: i64) -> &scene::Lane {
    map.lane(map.index_of(id).unwrap_or_else(|| panic!("lane {id}")))
}

fn ids(map: &LaneMap, indices: &[usize]) -> Vec<i64> {
    let mut v: Vec<i64> = indices.iter().map(|&i| map.lane(i).id).collect();
    v.sort_unstable();
    v
}

/// A straight road along +x: lanes 10 (right) and 11
/// (left), continued by 12 and 13 at x = 100 m, and the oncoming lane 14. Way 103
/// (the left bound of 11) and way 204 are stored against the driving direction.
fn straight_road() -> Osm {
    let mut m = Osm::default();
    let xs = [0.0, 25.0, 50.0, 75.0, 100.0];
    let row = |m: &mut Osm, id: i64, y: f64, x0: f64| {
        let pts: Vec<(f64, f64)> = xs.iter().map(|x| (x + x0, y)).collect();
        m.line(id, &pts)
    };
    let b0 = row(&mut m, 101, 0.0, 0.0);
    let b1 = row(&mut m, 102, 3.5, 0.0);
    let b2 = row(&mut m, 103, 7.0, 0.0);
    let b3 = row(&mut m, 104, -3.5, 0.0);
    // Reverse way 103's stored order.
    if let Some(w) = m.ways.iter_mut().find(|w| w.0 == b2) {
        w.1.reverse();
    }
    // The second segment shares the first one's end nodes.
    let seg2 = |m: &mut Osm, id: i64, first: i64, y: f64| {
        let mut nodes = vec![first];
        nodes.extend(xs[1..].iter().map(|x| m.node(x + 100.0, y)));
        m.way(id, nodes, "line_thin")
    };
    let end = |m: &Osm, w: i64, rev: bool| {
        let n = m.nodes_of(w);
        if rev { n[0] } else { n[n.len() - 1] }
    };
    let (e0, e1, e2) = (end(&m, b0, false), end(&m, b1, false), end(&m, b2, true));
    let c0 = seg2(&mut m, 201, e0, 0.0);
    let c1 = seg2(&mut m, 202, e1, 3.5);
    let c2 = seg2(&mut m, 203, e2, 7.0);
    m.lanelet(10, b1, b0, "");
    m.lanelet(11, b2, b1, "    <tag k='one_way' v='yes'/>\n");
    m.lanelet(12, c1, c0, "");
    m.lanelet(13, c2, c1, "");
    // Lane 15 at y -3.5..0 shares way 101 with lane 10 as its left bound (the
    // reader finds it drives +x like 10). Oncoming lane 14 at y 7..10.5 drives
    // -x: its left bound is way 103 (lane 11's left) run the other way.
    m.lanelet(15, b0, b3, "");
    let back: Vec<(f64, f64)> = xs.iter().rev().map(|&x| (x, 10.5)).collect();
    let far = m.line(204, &back);
    m.lanelet(14, b2, far, "");
    m
}

#[test]
fn straight_road_lanes_neighbours_and_successors() {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("road.osm");
    straight_road().write(&path);
    let read = read_map(&path, GeoOrigin::default(), "ROAD").expect("map loads");
    let map = &read.map;
    assert_eq!(read.summary.lanelets, 6);
    assert_eq!(map.len(), 6);
    let proj = UtmProjector::new(GeoOrigin::default()).expect("origin");
    // Lane 10 runs +x along y = 1.75 m (projected), lane 11 along y = 5.25 m.
    let l10 = lane(map, 10);
    let l11 = lane(map, 11);
    let p = |x: f64, y: f64| proj.forward(y * DEG_PER_M_LAT, x * DEG_PER_M_LON);
    let (s10, e10) = (l10.centerline[0], *l10.centerline.last().expect("pts"));
    assert!(s10.distance(p(0.0, 1.75)) < 1e-3, "{s10:?}");
    assert!(e10.distance(p(100.0, 1.75)) < 1e-3, "{e10:?}");
    // Lane 11's left way is stored backwards: the lane still runs +x.
    assert!(l11.centerline[0].distance(p(0.0, 5.25)) < 1e-3);
    assert!(read.summary.reoriented >= 1);
    assert_eq!(l10.left_neighbor, map.index_of(11));
    assert_eq!(l11.right_neighbor, map.index_of(10));
    assert_eq!(l10.right_neighbor, map.index_of(15));
    assert_eq!(lane(map, 15).left_neighbor, map.index_of(10));
    assert_eq!(l11.left_neighbor, None, "the oncoming lane is no neighbour");
    assert_eq!(ids(map, &l10.successors), vec![12]);
    assert_eq!(ids(map, &l11.successors), vec![13]);
    assert_eq!(ids(map, &lane(map, 13).predecessors), vec![11]);
    let l14 = lane(map, 14);
    assert!(l14.centerline[0].x > l14.centerline.last().expect("pts").x);
    assert_eq!((l14.left_neighbor, l14.right_neighbor), (None, None));
    assert!(l14.successors.is_empty() && l14.predecessors.is_empty());
}

/// A Lanelet2 map that starts with a UTF-8 byte-order mark reads as without it.
#[test]
fn lanelet2_map_with_a_byte_order_mark() {
    let dir = tempfile::tempdir().expect("tmp");
    let (plain, bom) = (dir.path().join("road.osm"), dir.path().join("bom.osm"));
    straight_road().write(&plain);
    let text = std::fs::read_to_string(&plain).expect("map");
    std::fs::write(&bom, format!("\u{feff}{text}")).expect("write");
    let a = read_map(&plain, GeoOrigin::default(), "ROAD").expect("plain");
    let b = read_map(&bom, GeoOrigin::default(), "ROAD").expect("BOM");
    assert_eq!(a.summary.lanelets, b.summary.lanelets);
    assert_eq!(lane(&a.map, 10).centerline, lane(&b.map, 10).centerline);
}

#[test]
fn bidirectional_lanelet_gives_two_lanes() {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("lane.osm");
    let mut m = Osm::default();
    let l = m.line(1, &[(0.0, 3.0), (50.0, 3.0)]);
    let r = m.line(2, &[(0.0, 0.0), (50.0, 0.0)]);
    m.lanelet(7, l, r, "    <tag k='one_way' v='no'/>\n");
    m.write(&path);
    let read = read_map(&path, GeoOrigin::default(), "X").expect("map");
    assert_eq!(read.summary.bidirectional, 1);
    let fwd = lane(&read.map, 7);
    let back = lane(&read.map, 7 + REVERSED_ID_OFFSET);
    assert!(fwd.centerline[0].x < 1.0 && back.centerline[0].x > 49.0);
    assert!(
        fwd.successors.is_empty(),
        "a lane and its reverse are no route"
    );
}

#[test]
fn merge_has_two_predecessors() {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("merge.osm");
    let mut m = Osm::default();
    // C: the through lane after the merge, from x = 50 to 100.
    let cl = m.line(1, &[(50.0, 3.5), (100.0, 3.5)]);
    let cr = m.line(2, &[(50.0, 0.0), (100.0, 0.0)]);
    let (c_left0, c_right0) = (m.nodes_of(cl)[0], m.nodes_of(cr)[0]);
    // B: the through lane before it.
    let bl0 = m.node(0.0, 3.5);
    let bl = m.way(3, vec![bl0, c_left0], "line_thin");
    let br0 = m.node(0.0, 0.0);
    let br = m.way(4, vec![br0, c_right0], "line_thin");
    // A: the merging lane, tapering from y 3.5..7 onto C's start.
    let al0 = m.node(0.0, 7.0);
    let al1 = m.node(30.0, 6.0);
    let al = m.way(5, vec![al0, al1, c_left0], "line_thin");
    let ar0 = m.node(0.0, 3.6);
    let ar1 = m.node(30.0, 2.5);
    let ar = m.way(6, vec![ar0, ar1, c_right0], "line_thin");
    m.lanelet(30, cl, cr, "");
    m.lanelet(31, bl, br, "");
    m.lanelet(32, al, ar, "");
    m.write(&path);
    let map = read_map(&path, GeoOrigin::default(), "MERGE")
        .expect("map")
        .map;
    assert_eq!(ids(&map, &lane(&map, 30).predecessors), vec![31, 32]);
    assert_eq!(ids(&map, &lane(&map, 31).successors), vec![30]);
    assert_eq!(ids(&map, &lane(&map, 32).successors), vec![30]);
}

/// A four-arm roundabout driven counter-clockwise: ring lanelets 40..43 between
/// the arms at 0°, 90°, 180°, 270°, entries 50..53 and exits 60..63 at the arms.
/// Ring 41's inner arc and both of ring 43's arcs are stored clockwise.
fn roundabout() -> Osm {
    let (inner, outer) = (13.0, 17.0);
    let mut m = Osm::default();
    let at = |r: f64, deg: f64| {
        let a = deg.to_radians();
        (r * a.cos(), r * a.sin())
    };
    let arm_inner: Vec<i64> = (0..4)
        .map(|k| {
            let (x, y) = at(inner, 90.0 * k as f64);
            m.node(x, y)
        })
        .collect();
    let arm_outer: Vec<i64> = (0..4)
        .map(|k| {
            let (x, y) = at(outer, 90.0 * k as f64);
            m.node(x, y)
        })
        .collect();
    let mut way_id = 1000;
    let mut arc = |m: &mut Osm, r: f64, k: usize, ends: (i64, i64), rev: bool| {
        let mut nodes = vec![ends.0];
        for j in 1..6 {
            let (x, y) = at(r, 90.0 * k as f64 + 15.0 * j as f64);
            nodes.push(m.node(x, y));
        }
        nodes.push(ends.1);
        if rev {
            nodes.reverse();
        }
        way_id += 1;
        m.way(way_id, nodes, "line_thin")
    };
    for k in 0..4 {
        let next = (k + 1) % 4;
        let l = arc(
            &mut m,
            inner,
            k,
            (arm_inner[k], arm_inner[next]),
            k == 1 || k == 3,
        );
        let r = arc(&mut m, outer, k, (arm_outer[k], arm_outer[next]), k == 3);
        m.lanelet(40 + k as i64, l, r, "");
    }
    for k in 0..4 {
        let deg = 90.0 * k as f64;
        let a = deg.to_radians();
        // Radial unit u and its counter-clockwise normal v.
        let (u, v) = ((a.cos(), a.sin()), (-a.sin(), a.cos()));
        let pt = |r: f64, lateral: f64| (r * u.0 + lateral * v.0, r * u.1 + lateral * v.1);
        // Entry, driving inward: its left is clockwise (−v).
        let e_l = m.nodes([(57.0, -4.0), (37.0, -4.0)].map(|(r, s)| pt(r, s)));
        let e_r = m.nodes([(57.0, -0.5), (37.0, -0.5)].map(|(r, s)| pt(r, s)));
        way_id += 1;
        let el = m.way(way_id, [e_l, vec![arm_inner[k]]].concat(), "line_thin");
        way_id += 1;
        let er = m.way(way_id, [e_r, vec![arm_outer[k]]].concat(), "line_thin");
        m.lanelet(50 + k as i64, el, er, "");
        // Exit, driving outward: its left is counter-clockwise (+v).
        let x_l = m.nodes([(37.0, 4.0), (57.0, 4.0)].map(|(r, s)| pt(r, s)));
        let x_r = m.nodes([(37.0, 0.5), (57.0, 0.5)].map(|(r, s)| pt(r, s)));
        way_id += 1;
        let xl = m.way(way_id, [vec![arm_inner[k]], x_l].concat(), "line_thin");
        way_id += 1;
        let xr = m.way(way_id, [vec![arm_outer[k]], x_r].concat(), "line_thin");
        m.lanelet(60 + k as i64, xl, xr, "");
    }
    m
}

#[test]
fn roundabout_ring_is_a_cycle_with_entries_and_exits() {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("ring.osm");
    roundabout().write(&path);
    let read = read_map(&path, GeoOrigin::default(), "RING").expect("map");
    let map = &read.map;
    assert_eq!(map.len(), 12);
    for k in 0..4i64 {
        let ring = lane(map, 40 + k);
        let next = 40 + (k + 1) % 4;
        let prev = 40 + (k + 3) % 4;
        assert_eq!(
            ids(map, &ring.successors),
            vec![next, 60 + (k + 1) % 4],
            "ring {k}"
        );
        assert_eq!(ids(map, &ring.predecessors), vec![prev, 50 + k], "ring {k}");
        // Counter-clockwise: the centerline turns left (positive cross product).
        let c = &ring.centerline;
        let (a, b, d) = (c[0], c[c.len() / 2], c[c.len() - 1]);
        let cross = (b.x - a.x) * (d.y - b.y) - (b.y - a.y) * (d.x - b.x);
        assert!(cross > 0.0, "ring lanelet {} runs clockwise", 40 + k);
        assert!((a.distance(Point2::new(0.0, 0.0)) - 15.0).abs() < 0.1);
    }
    // Around the ring and back in four steps.
    let mut at = map.index_of(40).expect("40");
    for _ in 0..4 {
        at = *map
            .lane(at)
            .successors
            .iter()
            .find(|&&s| (40..44).contains(&map.lane(s).id))
            .expect("ring successor");
    }
    assert_eq!(map.lane(at).id, 40);
}

#[test]
fn projection_matches_proj() {
    // Reference values: pyproj 3 (PROJ's extended transverse Mercator, the same
    // series as GeographicLib), UTM zone 31 N / 32 N on WGS84, minus the origin.
    let cases = [
        ((0.0, 0.0), (0.009, 0.009), (1002.8582549, 996.1365605)),
        ((0.0, 0.0), (0.0005, 0.0003), (33.4286187, 55.3413627)),
        ((0.0, 0.0), (-0.004, 0.002), (222.8580083, -442.7302089)),
        (
            (49.0, 8.42),
            (49.00345654351, 8.42427590707),
            (315.6625535, 381.8643492),
        ),
        ((49.0, 8.42), (49.009, 8.433), (958.3192174, 993.2981460)),
    ];
    for ((olat, olon), (lat, lon), (x, y)) in cases {
        let p = UtmProjector::new(GeoOrigin {
            lat_deg: olat,
            lon_deg: olon,
        })
        .expect("origin")
        .forward(lat, lon);
        assert!(
            (p.x - x).abs() < 1e-3 && (p.y - y).abs() < 1e-3,
            "({lat}, {lon}) about ({olat}, {olon}): {p:?}, PROJ says ({x}, {y})"
        );
    }
    assert!("91,0".parse::<GeoOrigin>().is_err());
    assert!("49.0;8.4".parse::<GeoOrigin>().is_err());
    assert_eq!(
        "49.0, 8.42".parse::<GeoOrigin>(),
        Ok(GeoOrigin {
            lat_deg: 49.0,
            lon_deg: 8.42
        })
    );
}

mod common;
use common::shared_data as shared;

#[test]
fn lanelet2_example_map_loads() {
    let Some(path) = shared("lanelet2/mapping_example.osm") else {
        return;
    };
    let origin: GeoOrigin = "49.0,8.42".parse().expect("origin");
    let read = read_map(&path, origin, "karlsruhe").expect("the example map loads");
    let s = &read.summary;
    // Counted independently with ElementTree: 2258 nodes, 1141 ways (one of
    // them, 44218, an empty `action='delete'` left by JOSM), 456 relations, 371
    // lanelets of which 337 road, 8 highway, 14 bicycle_lane.
    assert_eq!(
        (s.nodes, s.ways, s.relations, s.lanelets),
        (2258, 1140, 456, 371)
    );
    assert_eq!(s.lanelets_by_subtype["road"], [337, 337]);
    assert_eq!(s.lanelets_by_subtype["highway"], [8, 8]);
    assert_eq!(s.lanelets_by_subtype["bicycle_lane"], [14, 14]);
    assert_eq!(s.lanelets_by_subtype["crosswalk"][1], 0);
    assert_eq!(s.bidirectional, 60 + 17 + 14);
    assert_eq!(s.lanes, 359 + s.bidirectional);
    assert_eq!(s.missing_regulatory_refs, 0);
    assert_eq!(s.regulatory_elements["traffic_light"], 6);
    assert!(s.controlled_lanes > 0);
    let map = &read.map;
    // The map spans lon 8.412..8.459, lat 49.002..49.011: within 3 km of the
    // origin. Most lanes are linked.
    assert!(map.lanes().iter().all(|l| {
        l.centerline
            .iter()
            .all(|p| p.x.abs() < 3000.0 && p.y.abs() < 3000.0)
    }));
    let linked = map
        .lanes()
        .iter()
        .filter(|l| !l.successors.is_empty() || !l.predecessors.is_empty())
        .count();
    assert!(
        linked * 10 >= map.len() * 9,
        "{linked} of {} lanes linked",
        map.len()
    );
    assert!(map.features().iter().any(|f| f.kind == "crosswalk"));
    eprintln!("lanelet2 example: {s:?}");
}

/// A release-shaped folder: `maps/ROAD.osm` and
/// `recorded_trackfiles/ROAD/vehicle_tracks_000.csv` (+ pedestrians).
fn release(dir: &Path, vehicles: &str, pedestrians: Option<&str>) -> PathBuf {
    std::fs::create_dir_all(dir.join("maps")).expect("maps");
    straight_road().write(&dir.join("maps/ROAD.osm"));
    let tracks = dir.join("recorded_trackfiles/ROAD");
    std::fs::create_dir_all(&tracks).expect("tracks");
    std::fs::write(tracks.join("vehicle_tracks_000.csv"), vehicles).expect("write");
    if let Some(p) = pedestrians {
        std::fs::write(tracks.join("pedestrian_tracks_000.csv"), p).expect("write");
    }
    tracks.join("vehicle_tracks_000.csv")
}

/// Vehicle 1 on lane 10 for 6 s at 10 m/s, vehicle 2 for the first 3 s; frames from 1.
fn vehicle_rows(with_agent_type: bool) -> String {
    let proj = UtmProjector::new(GeoOrigin::default()).expect("origin");
    let mut s = String::from(if with_agent_type {
        "track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,psi_rad,length,width\n"
    } else {
        "track_id,frame_id,timestamp_ms,x,y,vx,vy,psi_rad,length,width\n"
    });
    for (id, frames, y) in [(1, 60, 1.75), (2, 30, 5.25)] {
        for f in 1..=frames {
            let x = 10.0 * (f - 1) as f64 * 0.1;
            let p = proj.forward(y * DEG_PER_M_LAT, x * DEG_PER_M_LON);
            let t = if with_agent_type { "car," } else { "" };
            let _ = writeln!(
                s,
                "{id},{f},{},{t}{:.3},{:.3},10.0,0.0,0.0,4.5,1.8",
                (f - 1) * 100,
                p.x,
                p.y
            );
        }
    }
    s
}

/// `root` is detected as INTERACTION and lists exactly `file`.
fn assert_only_interaction_file(root: &Path, file: &Path) {
    assert_eq!(
        dataset::detect(root).expect("detect"),
        DatasetKind::Interaction
    );
    assert_eq!(
        dataset::list_files(root, DatasetKind::Interaction).expect("list"),
        vec![file.to_path_buf()]
    );
}

fn options(root: &Path) -> ReadOptions {
    ReadOptions::for_dir(root, DatasetKind::Interaction, None).expect("maps load")
}

#[test]
fn track_files_become_argoverse_shaped_scenarios() {
    let dir = tempfile::tempdir().expect("tmp");
    let mut peds = String::from("track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy\n");
    for f in 1..=60 {
        let _ = writeln!(
            peds,
            "P1,{f},{},pedestrian/bicycle,5.0,-6.0,0.0,1.0",
            (f - 1) * 100
        );
    }
    let file = release(dir.path(), &vehicle_rows(true), Some(&peds));
    assert_only_interaction_file(dir.path(), &file);
    let opts = options(dir.path());
    let scenarios = dataset::read_file(&file, DatasetKind::Interaction, &opts).expect("reads");
    // 60 frames, windows of 50 with a stride of 10: 2 windows, only vehicle 1
    // is present throughout; the pedestrian is never focal.
    let got: Vec<&str> = scenarios.iter().map(|s| s.id.as_str()).collect();
    assert_eq!(got, vec!["ROAD_000_t0_1", "ROAD_000_t10_1"]);
    let s = &scenarios[0];
    assert_eq!((s.obs_steps, s.pred_steps, s.steps()), (20, 30, 50));
    assert_eq!(s.city, "ROAD");
    assert_eq!(s.dataset, DatasetKind::Interaction);
    assert!((s.timestamps_s[1] - 0.1).abs() < 1e-12);
    assert_eq!(s.focal_track().id, "1");
    assert_eq!(s.focal_track().category, TrackCategory::Focal);
    let ped = s.tracks.iter().find(|t| t.id == "P1").expect("pedestrian");
    assert_eq!(ped.object_type, ObjectType::Pedestrian);
    assert_eq!(ped.category, TrackCategory::Other);
    let map = s.map.as_ref().expect("map");
    // The focal agent drives on lane 10's centerline.
    let p = s.focal_track().position(5).expect("pos");
    assert!(map.distance_to_lane(map.index_of(10).expect("10"), p) < 0.01);
    let second = &scenarios[1];
    assert!((second.timestamps_s[0] - 1.0).abs() < 1e-12);
    assert!(
        second.tracks.iter().any(|t| t.id == "2"),
        "vehicle 2 is seen in the second window too"
    );

    // The INTERACTION window shape, 1 s + 3 s.
    let short = ReadOptions {
        windows: WindowOptions {
            obs_s: 1.0,
            pred_s: 3.0,
            stride_s: 1.0,
        },
        ..opts
    };
    let s2 = dataset::read_file(&file, DatasetKind::Interaction, &short).expect("reads");
    assert_eq!((s2[0].obs_steps, s2[0].pred_steps), (10, 30));
    assert_eq!(s2.iter().filter(|s| s.focal_track().id == "2").count(), 0);
}

#[test]
fn older_files_without_agent_type_are_read_by_column_name() {
    let dir = tempfile::tempdir().expect("tmp");
    let file = release(dir.path(), &vehicle_rows(false), None);
    let scenarios =
        dataset::read_file(&file, DatasetKind::Interaction, &options(dir.path())).expect("reads");
    assert_eq!(scenarios.len(), 2);
    assert_eq!(scenarios[0].focal_track().object_type, ObjectType::Vehicle);
    // A UTF-8 byte-order mark before the header is accepted, as by every reader.
    let file = release(dir.path(), &format!("\u{feff}{}", vehicle_rows(true)), None);
    let scenarios =
        dataset::read_file(&file, DatasetKind::Interaction, &options(dir.path())).expect("BOM");
    assert_eq!(scenarios.len(), 2);
}

#[test]
fn bad_inputs_name_file_and_place() {
    let dir = tempfile::tempdir().expect("tmp");
    // A frame that goes back, at line 4 of the file.
    let mut rows = vehicle_rows(true);
    let lines: Vec<&str> = rows.lines().collect();
    let mut swapped: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
    swapped.swap(2, 3);
    rows = swapped.join("\n") + "\n";
    let file = release(dir.path(), &rows, None);
    let e = dataset::read_file(&file, DatasetKind::Interaction, &options(dir.path()))
        .expect_err("frames go back");
    assert_eq!(e.file, file);
    assert_eq!(e.location, Location::Line(4), "{e}");
    assert!(e.to_string().contains("does not increase"), "{e}");

    // A location with no map names the track file and the expected map.
    let other = dir.path().join("recorded_trackfiles/NOWHERE");
    std::fs::create_dir_all(&other).expect("dir");
    let lost = other.join("vehicle_tracks_003.csv");
    std::fs::write(&lost, vehicle_rows(true)).expect("write");
    let e = dataset::read_file(&lost, DatasetKind::Interaction, &options(dir.path()))
        .expect_err("no map");
    assert_eq!(e.file, lost);
    match &e.kind {
        ErrorKind::NoMap {
            location,
            expected,
            present,
        } => {
            assert!(!present);
            assert_eq!(location, "NOWHERE");
            assert!(
                expected.ends_with("maps/NOWHERE.osm"),
                "{}",
                expected.display()
            );
        }
        other => panic!("{other:?}"),
    }

    // A lanelet whose member way is missing names the relation.
    let bad = dir.path().join("bad.osm");
    let mut m = Osm::default();
    let l = m.line(1, &[(0.0, 3.0), (50.0, 3.0)]);
    m.lanelet(77, l, 999, "");
    m.write(&bad);
    let e = read_map(&bad, GeoOrigin::default(), "BAD").expect_err("missing way");
    assert!(
        matches!(&e.location, Location::Record(r) if r.starts_with("relation 77")),
        "{e}"
    );
    assert!(e.to_string().contains("999"), "{e}");

    // Placeholder lat / lon with the geometry in local_x / local_y tags: refused,
    // saying so, instead of a map of zero-length lanes.
    let flat = dir.path().join("flat.osm");
    let mut xml = String::from("<?xml version='1.0'?>\n<osm version='0.6'>\n");
    for (id, x) in [(1, 0.0), (2, 50.0), (3, 0.0), (4, 50.0)] {
        let y = if id <= 2 { 3.5 } else { 0.0 };
        let _ = writeln!(
            xml,
            "  <node id='{id}' lat='0.0' lon='0.0'><tag k='local_x' v='{x}'/><tag k='local_y' v='{y}'/></node>"
        );
    }
    xml.push_str(
        "  <way id='10'><nd ref='1'/><nd ref='2'/><tag k='type' v='line_thin'/></way>\n  <way id='11'><nd ref='3'/><nd ref='4'/><tag k='type' v='line_thin'/></way>\n  <relation id='20'><member type='way' ref='10' role='left'/><member type='way' ref='11' role='right'/><tag k='type' v='lanelet'/><tag k='subtype' v='road'/></relation>\n</osm>\n",
    );
    std::fs::write(&flat, xml).expect("write");
    let e = read_map(&flat, GeoOrigin::default(), "FLAT").expect_err("one point");
    assert!(
        e.to_string().contains("all 4 nodes project to one point"),
        "{e}"
    );
    assert!(e.to_string().contains("local_x"), "{e}");

    // A 20 Hz file (50 ms per frame) is refused as such.
    let fast: String = vehicle_rows(true)
        .lines()
        .enumerate()
        .map(|(i, l)| {
            let mut f: Vec<String> = l.split(',').map(str::to_string).collect();
            if i > 0 {
                let ms: i64 = f[2].parse().expect("ms");
                f[2] = (ms / 2).to_string();
            }
            f.join(",") + "\n"
        })
        .collect();
    let file = release(dir.path(), &fast, None);
    let e = dataset::read_file(&file, DatasetKind::Interaction, &options(dir.path()))
        .expect_err("20 Hz");
    assert!(e.to_string().contains("frames are 50.0 ms apart"), "{e}");

    // An agent_type the format does not define is an error at its line.
    let rows = vehicle_rows(true);
    let file = release(dir.path(), &rows.replacen(",car,", ",spaceship,", 1), None);
    let e = dataset::read_file(&file, DatasetKind::Interaction, &options(dir.path()))
        .expect_err("unknown agent_type");
    assert_eq!(
        e.kind,
        ErrorKind::Unknown {
            what: "agent_type",
            name: "spaceship".into()
        }
    );
    assert_eq!(e.location, Location::Line(2), "{e}");

    // A row with more fields than the header is refused at its line.
    let rows = vehicle_rows(true);
    let file = release(
        dir.path(),
        &rows.replacen(",4.5,1.8\n", ",4.5,1.8,9\n", 2),
        None,
    );
    let e = dataset::read_file(&file, DatasetKind::Interaction, &options(dir.path()))
        .expect_err("extra field");
    assert_eq!(
        e.kind,
        ErrorKind::Invalid("12 field(s), the header has 11".into())
    );
    assert_eq!(e.location, Location::Line(2), "{e}");

    // A missing column is named.
    let file = release(
        dir.path(),
        "track_id,frame_id,timestamp_ms,x\n1,1,0,0.0\n",
        None,
    );
    let e = dataset::read_file(&file, DatasetKind::Interaction, &options(dir.path()))
        .expect_err("no y");
    assert_eq!(e.kind, ErrorKind::MissingColumn("y".into()));
    let _ = interaction::STEP_HZ;
}

/// One track of a case: (track id, agent_type, frames, lateral offset m).
type CaseTrack = (&'static str, &'static str, i64, f64);

/// Prediction-challenge rows (`case_id` first, written as pandas does, `1.0`):
/// per case, (track, agent_type, frames, lateral offset m); frames from 1,
/// `timestamp_ms` from 100, 10 m/s along lane 10 (y 1.75) or lane 11 (y 5.25).
fn case_rows(cases: &[(i64, &[CaseTrack])]) -> String {
    let proj = UtmProjector::new(GeoOrigin::default()).expect("origin");
    let mut s = String::from(
        "case_id,track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,psi_rad,length,width\n",
    );
    for (case, tracks) in cases {
        for &(id, kind, frames, y) in *tracks {
            for f in 1..=frames {
                let x = 2.0 + 10.0 * (f - 1) as f64 * 0.1;
                let p = proj.forward(y * DEG_PER_M_LAT, x * DEG_PER_M_LON);
                let _ = writeln!(
                    s,
                    "{case}.0,{id},{f},{},{kind},{:.3},{:.3},10.0,0.0,0.0,4.5,1.8",
                    f * 100,
                    p.x,
                    p.y
                );
            }
        }
    }
    s
}

/// The multi-agent release's layout: `maps/ROAD.osm` and `train/ROAD_train.csv`.
fn challenge_release(dir: &Path, name: &str, rows: &str) -> PathBuf {
    std::fs::create_dir_all(dir.join("maps")).expect("maps");
    straight_road().write(&dir.join("maps/ROAD.osm"));
    std::fs::create_dir_all(dir.join("train")).expect("train");
    let file = dir.join("train").join(name);
    std::fs::write(&file, rows).expect("write");
    file
}

#[test]
fn prediction_challenge_cases_become_one_window_each() {
    let dir = tempfile::tempdir().expect("tmp");
    // Case 1: vehicles 1 (40 frames) and 2 (20 frames) and a pedestrian; case 2
    // reuses track id 1 and frame ids 1..40 on the other lane.
    let rows = case_rows(&[
        (
            1,
            &[
                ("1", "car", 40, 1.75),
                ("2", "car", 20, 5.25),
                ("P", "pedestrian/bicycle", 40, -6.0),
            ],
        ),
        (2, &[("1", "car", 40, 5.25)]),
    ]);
    let file = challenge_release(dir.path(), "ROAD_train.csv", &rows);
    assert_eq!(
        interaction::case_file_parts(&file),
        Some(("ROAD".to_string(), "train"))
    );
    assert_eq!(interaction::location_of(&file), "ROAD");
    assert_eq!(
        DatasetKind::from_path(&file),
        Some(DatasetKind::Interaction)
    );
    assert_only_interaction_file(dir.path(), &file);
    // From the train folder itself the maps are found at ../maps.
    let train_dir = dir.path().join("train");
    assert_eq!(
        dataset::detect(&train_dir).expect("detect train/"),
        DatasetKind::Interaction
    );
    let opts = ReadOptions::for_dir(&train_dir, DatasetKind::Interaction, None).expect("maps");
    let scenarios = dataset::read_file(&file, DatasetKind::Interaction, &opts).expect("reads");
    let got: Vec<&str> = scenarios.iter().map(|s| s.id.as_str()).collect();
    // Vehicle 2 is not in every frame of case 1, the pedestrian is never focal.
    assert_eq!(got, vec!["ROAD_train_c1_t0_1", "ROAD_train_c2_t0_1"]);
    for s in &scenarios {
        assert_eq!((s.obs_steps, s.pred_steps), (10, 30), "{}", s.id);
        assert_eq!(s.city, "ROAD");
        assert!((s.timestamps_s[0] - 0.1).abs() < 1e-12);
        assert!((s.timestamps_s[39] - 4.0).abs() < 1e-12);
    }
    let (c1, c2) = (&scenarios[0], &scenarios[1]);
    assert_eq!(c1.tracks.len(), 3);
    let two = c1.tracks.iter().find(|t| t.id == "2").expect("vehicle 2");
    assert_eq!(two.states.iter().filter(|s| s.is_some()).count(), 20);
    // Case 2's track 1 is its own vehicle: 40 states on lane 11, none of case 1's.
    assert_eq!(c2.tracks.len(), 1);
    let map = c2.map.as_ref().expect("map");
    let focal = c2.focal_track();
    assert_eq!(focal.states.iter().filter(|s| s.is_some()).count(), 40);
    for k in [0, 20, 39] {
        let p = focal.position(k).expect("pos");
        assert!(map.distance_to_lane(map.index_of(11).expect("11"), p) < 0.01);
    }
    // `--window` applies to recorded track files only: a 0.5 s + 0.5 s window
    // every 0.1 s would give many scenarios per case.
    let other_window = ReadOptions {
        windows: WindowOptions {
            obs_s: 0.5,
            pred_s: 0.5,
            stride_s: 0.1,
        },
        ..opts.clone()
    };
    let again = dataset::read_file(&file, DatasetKind::Interaction, &other_window).expect("reads");
    let shapes: Vec<(usize, usize)> = again.iter().map(|s| (s.obs_steps, s.pred_steps)).collect();
    assert_eq!(shapes, vec![(10, 30), (10, 30)]);
    // Test files have no futures: a folder listing leaves them out (a release
    // root holds test_*/ beside train/), reading one directly names why.
    let test_dir = dir.path().join("test_multi-agent");
    std::fs::create_dir_all(&test_dir).expect("test dir");
    std::fs::write(test_dir.join("ROAD_obs.csv"), &rows).expect("write");
    assert_eq!(
        dataset::list_files(dir.path(), DatasetKind::Interaction).expect("list"),
        vec![file.clone()]
    );
    let only_tests = tempfile::tempdir().expect("tmp");
    std::fs::write(only_tests.path().join("ROAD_obs.csv"), &rows).expect("write");
    let e = dataset::detect(only_tests.path()).expect_err("nothing to read");
    assert!(e.to_string().contains("_obs.csv"), "{e}");
}

#[test]
fn prediction_challenge_bad_inputs_name_file_and_case() {
    let dir = tempfile::tempdir().expect("tmp");
    let root = dir.path();
    let read = |file: &Path| {
        dataset::read_file(file, DatasetKind::Interaction, &options(root)).expect_err("refused")
    };
    // A test file has no futures.
    let obs = challenge_release(
        root,
        "ROAD_obs.csv",
        &case_rows(&[(1, &[("1", "car", 10, 1.75)])]),
    );
    let e = read(&obs);
    assert_eq!(e.file, obs);
    assert!(e.to_string().contains("test file"), "{e}");
    // A case longer than 40 frames is named; a shorter one is padded, so its
    // vehicle is not in every frame and it gives no scenario.
    let long = challenge_release(
        root,
        "ROAD_val.csv",
        &case_rows(&[
            (1, &[("1", "car", 40, 1.75)]),
            (7, &[("1", "car", 45, 1.75)]),
        ]),
    );
    let e = read(&long);
    assert!(
        e.to_string()
            .contains("case 7: frame_id spans 1..=45, 45 frames; a case has 40"),
        "{e}"
    );
    // At the first row past frame 40: header, 40 rows of case 1, 40 of case 7.
    assert_eq!(e.location, Location::Line(82), "{e}");
    let short = challenge_release(
        root,
        "ROAD_val.csv",
        &case_rows(&[
            (1, &[("1", "car", 40, 1.75)]),
            (7, &[("1", "car", 20, 1.75)]),
        ]),
    );
    let scenarios = dataset::read_file(&short, DatasetKind::Interaction, &options(root))
        .expect("a short case reads");
    let ids: Vec<&str> = scenarios.iter().map(|s| s.id.as_str()).collect();
    assert_eq!(ids, vec!["ROAD_val_c1_t0_1"]);
    // Frames going back within a case name the case and the line.
    let rows = case_rows(&[(3, &[("1", "car", 40, 1.75)])]);
    let mut lines: Vec<&str> = rows.lines().collect();
    lines.swap(2, 3);
    let back = challenge_release(root, "ROAD_train.csv", &(lines.join("\n") + "\n"));
    let e = read(&back);
    assert_eq!(e.location, Location::Line(4), "{e}");
    assert!(
        e.to_string()
            .contains("of track 1 in case 3 does not increase"),
        "{e}"
    );
    // A case_id that is not an integer.
    let e = read(&challenge_release(
        root,
        "ROAD_train.csv",
        &rows.replacen("3.0,", "3.5,", 1),
    ));
    assert!(
        e.to_string().contains("case_id 3.5 is not an integer"),
        "{e}"
    );
    // A challenge-named file without case_id, and a track file with one.
    let no_case = challenge_release(root, "ROAD_train.csv", &vehicle_rows(true));
    assert_eq!(
        read(&no_case).kind,
        ErrorKind::MissingColumn("case_id".into())
    );
    let track = release(root, &rows, None);
    let e = read(&track);
    assert!(e.to_string().contains("has a case_id column"), "{e}");
}

#[test]
fn generated_release_reads_back_on_its_lanes() {
    use scene::interaction_synth::{LOCATIONS, ReleaseSpec, write_release};
    let dir = tempfile::tempdir().expect("tmp");
    let spec = ReleaseSpec {
        vehicles_per_file: 12,
        duration_s: 60.0,
        ..ReleaseSpec::default()
    };
    let stats = write_release(dir.path(), &spec).expect("writes");
    assert_eq!(stats.track_files.len(), LOCATIONS.len());
    // Byte-identical for the same spec.
    let again = tempfile::tempdir().expect("tmp");
    write_release(again.path(), &spec).expect("writes");
    for f in &stats.track_files {
        let rel = f.strip_prefix(dir.path()).expect("inside");
        assert_eq!(
            std::fs::read(f).ok(),
            std::fs::read(again.path().join(rel)).ok()
        );
    }
    let opts = options(dir.path());
    let maps = opts.locations.as_ref().expect("maps");
    assert_eq!(maps.locations().len(), 3);
    let ring = &maps.summaries()["GEN_CHN_Roundabout"];
    assert_eq!(ring.lanes, 12);
    let files = dataset::list_files(dir.path(), DatasetKind::Interaction).expect("list");
    let mut written = stats.track_files.clone();
    written.sort();
    assert_eq!(files, written);
    let mut total = 0;
    for f in &files {
        let scenarios = dataset::read_file(f, DatasetKind::Interaction, &opts).expect("reads");
        total += scenarios.len();
        for s in &scenarios {
            let map = s.map.as_ref().expect("map");
            for step in 0..s.obs_steps {
                let p = s.focal_track().position(step).expect("focal observed");
                let d = map.nearest_lane_distance(p, 50.0).expect("near a lane");
                // Vehicles keep within 0.3 m of the centerline (plus the
                // chord of a joined route at lanelet ends).
                assert!(d < 0.5, "{}: {d} m off the lanes at step {step}", s.id);
            }
        }
    }
    assert!(total > 0);
}

#[test]
fn inverse_projection_round_trips() {
    for origin in [GeoOrigin::default(), "49.0,8.42".parse().expect("origin")] {
        let proj = UtmProjector::new(origin).expect("origin");
        for &(x, y) in &[
            (0.0, 0.0),
            (1000.0, -500.0),
            (-2500.0, 3000.0),
            (20_000.0, 15_000.0),
        ] {
            let (lat, lon) = proj.inverse(Point2::new(x, y));
            let back = proj.forward(lat, lon);
            assert!(
                back.distance(Point2::new(x, y)) < 1e-6,
                "{origin:?} ({x}, {y}) -> {back:?}"
            );
        }
    }
}
