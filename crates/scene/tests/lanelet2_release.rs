//! Lanelet2 maps as the current INTERACTION release ships them: bounds made of
//! several ways, a map that fails affecting only its own location, and nodes
//! too far from the origin. Hand-written OSM maps in temporary folders.

use std::fmt::Write as _;
use std::path::Path;

use scene::dataset::{self, ReadOptions};
use scene::lanelet2::{GeoOrigin, UtmProjector, read_map};
use scene::{DatasetKind, ErrorKind, LaneMap, Location};

/// Degrees per metre near (0, 0), to place hand-made nodes.
const DEG_PER_M_LAT: f64 = 1.0 / 110_574.0;
const DEG_PER_M_LON: f64 = 1.0 / 111_320.0;

/// An OSM file under construction: nodes (id, x m, y m), ways, relations.
#[derive(Default)]
struct Osm {
    nodes: Vec<(i64, f64, f64)>,
    ways: Vec<(i64, Vec<i64>)>,
    relations: Vec<String>,
}

impl Osm {
    fn node(&mut self, x: f64, y: f64) -> i64 {
        let id = 1000 + self.nodes.len() as i64;
        self.nodes.push((id, x, y));
        id
    }
    /// Nodes along y = `y` at each x of `xs`.
    fn row(&mut self, y: f64, xs: &[f64]) -> Vec<i64> {
        xs.iter().map(|&x| self.node(x, y)).collect()
    }
    fn way(&mut self, id: i64, nodes: &[i64]) -> i64 {
        self.ways.push((id, nodes.to_vec()));
        id
    }
    /// A road lanelet with its `left` and `right` members, in the order given.
    fn lanelet(&mut self, id: i64, left: &[i64], right: &[i64]) {
        let mut r = format!("  <relation id='{id}'>\n");
        for (role, ways) in [("left", left), ("right", right)] {
            for w in ways {
                let _ = writeln!(r, "    <member type='way' ref='{w}' role='{role}'/>");
            }
        }
        r.push_str("    <tag k='type' v='lanelet'/>\n    <tag k='subtype' v='road'/>\n");
        r.push_str("  </relation>\n");
        self.relations.push(r);
    }
    fn xml(&self) -> String {
        let mut s = String::from("<?xml version='1.0' encoding='UTF-8'?>\n<osm version='0.6'>\n");
        for (id, x, y) in &self.nodes {
            let _ = writeln!(
                s,
                "  <node id='{id}' lat='{:.11}' lon='{:.11}'/>",
                y * DEG_PER_M_LAT,
                x * DEG_PER_M_LON
            );
        }
        for (id, nodes) in &self.ways {
            let _ = writeln!(s, "  <way id='{id}'>");
            for n in nodes {
                let _ = writeln!(s, "    <nd ref='{n}'/>");
            }
            let _ = writeln!(s, "    <tag k='type' v='line_thin'/>\n  </way>");
        }
        for r in &self.relations {
            s.push_str(r);
        }
        s.push_str("</osm>\n");
        s
    }
    fn write(&self, path: &Path) {
        std::fs::write(path, self.xml()).expect("write map");
    }
}

fn rev(v: &[i64]) -> Vec<i64> {
    v.iter().rev().copied().collect()
}

fn lane(map: &LaneMap, id: i64) -> &scene::Lane {
    map.lane(map.index_of(id).unwrap_or_else(|| panic!("lane {id}")))
}

fn ids(map: &LaneMap, indices: &[usize]) -> Vec<i64> {
    indices.iter().map(|&i| map.lane(i).id).collect()
}

/// Two lanes side by side along +x from x 0 to 100 (10: y 0..3.5; 11: y
/// 3.5..7), whose bounds are several ways as in the INTERACTION release, and
/// lane 12 continuing lane 10 to x 150 with single-way bounds.
///
/// - the shared middle line (y 3.5) is ways 21 (x 0..30), 22 (30..60, stored
///   backwards) and 23 (60..100): lane 10's `left` lists them 21, 22, 23;
///   lane 11's `right` lists them the other way round, 23, 22, 21;
/// - lane 10's `right` (y 0) is 31 (stored backwards, x 30..0) then 32 (30..100):
///   the first way must be turned to meet the second;
/// - lane 11's `left` (y 7) is 42 (x 50..100) then 41 (0..50): a chain stored
///   against the driving direction.
fn chained_road() -> Osm {
    let mut m = Osm::default();
    let mid = m.row(3.5, &[0.0, 15.0, 30.0, 45.0, 60.0, 80.0, 100.0]);
    let w21 = m.way(21, &mid[0..=2]);
    let w22 = m.way(22, &rev(&mid[2..=4]));
    let w23 = m.way(23, &mid[4..=6]);
    let low = m.row(0.0, &[0.0, 30.0, 60.0, 100.0]);
    let w31 = m.way(31, &rev(&low[0..=1]));
    let w32 = m.way(32, &low[1..=3]);
    let high = m.row(7.0, &[0.0, 50.0, 100.0]);
    let w41 = m.way(41, &high[0..=1]);
    let w42 = m.way(42, &high[1..=2]);
    m.lanelet(10, &[w21, w22, w23], &[w31, w32]);
    m.lanelet(11, &[w42, w41], &[w23, w22, w21]);
    // Lane 12 starts at the last nodes of lane 10's chained bounds.
    let mut next_left = vec![mid[6]];
    next_left.extend(m.row(3.5, &[125.0, 150.0]));
    let mut next_right = vec![low[3]];
    next_right.extend(m.row(0.0, &[125.0, 150.0]));
    let l = m.way(51, &next_left);
    let r = m.way(52, &next_right);
    m.lanelet(12, &[l], &[r]);
    m
}

#[test]
fn bounds_of_several_ways_are_chained_in_both_orientations() {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("CHAINED.osm");
    chained_road().write(&path);
    // The reader as found refused this map: "lanelet has 3 'left' member(s), need exactly 1".
    let read = read_map(&path, GeoOrigin::default(), "CHAINED").expect("chained bounds load");
    let map = &read.map;
    assert_eq!(map.len(), 3);
    let proj = UtmProjector::new(GeoOrigin::default()).expect("origin");
    let at = |x: f64, y: f64| proj.forward(y * DEG_PER_M_LAT, x * DEG_PER_M_LON);
    for (id, y) in [(10, 1.75), (11, 5.25)] {
        let l = lane(map, id);
        let (first, last) = (l.centerline[0], l.centerline[l.centerline.len() - 1]);
        // Both lanes run +x from 0 to 100 m along their middle.
        assert!(
            first.distance(at(0.0, y)) < 0.05,
            "lane {id} starts at {first:?}"
        );
        assert!(
            last.distance(at(100.0, y)) < 0.05,
            "lane {id} ends at {last:?}"
        );
        for p in &l.centerline {
            assert!(
                (p.y - at(p.x, y).y).abs() < 0.05,
                "lane {id}: {p:?} off y {y}"
            );
        }
        // The chained bounds keep every node once, in driving order.
        let left = l.left_boundary.as_ref().expect("left");
        assert!(left.windows(2).all(|w| w[1].x > w[0].x), "lane {id} left");
        let right = l.right_boundary.as_ref().expect("right");
        assert!(right.windows(2).all(|w| w[1].x > w[0].x), "lane {id} right");
    }
    assert_eq!(lane(map, 10).left_boundary.as_ref().map(Vec::len), Some(7));
    assert_eq!(lane(map, 10).right_boundary.as_ref().map(Vec::len), Some(4));
    assert_eq!(lane(map, 11).left_boundary.as_ref().map(Vec::len), Some(3));
    // Neighbours through the shared chained middle line, whichever member
    // order each lanelet lists it in.
    let (l10, l11) = (lane(map, 10), lane(map, 11));
    assert_eq!(l10.left_neighbor.map(|i| map.lane(i).id), Some(11));
    assert_eq!(l11.right_neighbor.map(|i| map.lane(i).id), Some(10));
    assert_eq!(l10.right_neighbor, None);
    assert_eq!(l11.left_neighbor, None);
    // Successor by the last nodes of the chained bounds.
    assert_eq!(ids(map, &l10.successors), vec![12]);
    assert_eq!(ids(map, &lane(map, 12).predecessors), vec![10]);
    assert!(l11.successors.is_empty());
}

#[test]
fn bound_ways_that_do_not_chain_name_the_lanelet_and_ways() {
    let dir = tempfile::tempdir().expect("tmp");
    let mut m = Osm::default();
    let left = m.row(3.5, &[0.0, 50.0]);
    let l = m.way(61, &left);
    let a = m.row(0.0, &[0.0, 20.0]);
    let b = m.row(0.0, &[30.0, 50.0]);
    let (wa, wb) = (m.way(71, &a), m.way(72, &b));
    m.lanelet(77, &[l], &[wa, wb]);
    let path = dir.path().join("GAP.osm");
    m.write(&path);
    let e = read_map(&path, GeoOrigin::default(), "GAP").expect_err("a gap in the bound");
    assert_eq!(e.file, path);
    assert!(
        matches!(&e.location, Location::Record(r) if r.starts_with("relation 77")),
        "{e}"
    );
    let text = e.to_string();
    for needed in [
        "lanelet 77",
        "'right' ways (71, 72) do not chain",
        "way 71",
        "way 72",
    ] {
        assert!(text.contains(needed), "{needed}: {text}");
    }
}

#[test]
fn a_lanelet_without_a_bound_is_still_refused() {
    let dir = tempfile::tempdir().expect("tmp");
    let mut m = Osm::default();
    let left = m.row(3.5, &[0.0, 50.0]);
    let l = m.way(61, &left);
    m.lanelet(78, &[l], &[]);
    let path = dir.path().join("HALF.osm");
    m.write(&path);
    let e = read_map(&path, GeoOrigin::default(), "HALF").expect_err("no right bound");
    assert!(e.to_string().contains("no 'right' member"), "{e}");
}

/// A one-lane map whose node 1002 (line 5) lies at (`lat`, `lon`) degrees, the rest near (0, 0).
fn map_with_node_at(lat: f64, lon: f64) -> String {
    let mut m = Osm::default();
    let left = m.row(3.5, &[0.0, 50.0]);
    let right = m.row(0.0, &[0.0, 50.0]);
    let (l, r) = (m.way(1, &left), m.way(2, &right));
    m.lanelet(5, &[l], &[r]);
    m.xml().replacen(
        "<node id='1002' lat='0.00000000000' lon='0.00000000000'/>",
        &format!("<node id='1002' lat='{lat}' lon='{lon}'/>"),
        1,
    )
}

#[test]
fn nodes_beyond_a_utm_zone_from_the_origin_are_refused_by_name() {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("FAR.osm");
    // Longitude 179 with the origin (0, 0): was accepted, 19,000 km off.
    std::fs::write(&path, map_with_node_at(0.0, 179.0)).expect("write");
    let e = read_map(&path, GeoOrigin::default(), "FAR").expect_err("lon 179");
    assert_eq!(e.file, path);
    assert!(matches!(e.location, Location::Line(5)), "{e}");
    let text = e.to_string();
    for needed in ["node 1002", "lat 0, lon 179", "origin (0, 0)", "--origin"] {
        assert!(text.contains(needed), "{needed}: {text}");
    }
    // 6 degrees north of the origin: 663 km, beyond the 500 km reach.
    std::fs::write(&path, map_with_node_at(6.0, 0.0)).expect("write");
    let e = read_map(&path, GeoOrigin::default(), "FAR").expect_err("lat 6");
    assert!(e.to_string().contains("node 1002"), "{e}");
    assert!(e.to_string().contains("km north"), "{e}");
    // A node 3 degrees (334 km) east is within reach: the map loads.
    std::fs::write(&path, map_with_node_at(0.0, 3.0)).expect("write");
    read_map(&path, GeoOrigin::default(), "NEAR").expect("within 500 km");
    // The same map about the right origin loads; about (0, 0) it is refused.
    let karlsruhe = map_with_node_at(49.0, 8.42)
        .replace("lat='0.", "lat='49.00")
        .replace("lon='0.", "lon='8.420");
    std::fs::write(&path, karlsruhe).expect("write");
    let origin: GeoOrigin = "49.0,8.42".parse().expect("origin");
    read_map(&path, origin, "KA").expect("about its own origin");
    let e = read_map(&path, GeoOrigin::default(), "KA").expect_err("about (0, 0)");
    assert!(e.to_string().contains("of longitude"), "{e}");
}

/// Vehicle 1 driving lane 10 of `chained_road` for 6 s at 10 m/s.
fn vehicle_rows() -> String {
    let proj = UtmProjector::new(GeoOrigin::default()).expect("origin");
    let mut s =
        String::from("track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,psi_rad,length,width\n");
    for f in 1..=60 {
        let x = (f - 1) as f64;
        let p = proj.forward(1.75 * DEG_PER_M_LAT, x * DEG_PER_M_LON);
        let _ = writeln!(
            s,
            "1,{f},{},car,{:.3},{:.3},10.0,0.0,0.0,4.5,1.8",
            (f - 1) * 100,
            p.x,
            p.y
        );
    }
    s
}

#[test]
fn a_map_that_fails_affects_only_its_own_locations_files() {
    let dir = tempfile::tempdir().expect("tmp");
    let root = dir.path();
    std::fs::create_dir_all(root.join("maps")).expect("maps");
    chained_road().write(&root.join("maps/GOOD.osm"));
    // A map whose bound ways do not chain, and one that is not XML.
    let mut bad = Osm::default();
    let left = bad.row(3.5, &[0.0, 50.0]);
    let l = bad.way(61, &left);
    let (a, b) = (bad.row(0.0, &[0.0, 20.0]), bad.row(0.0, &[30.0, 50.0]));
    let (wa, wb) = (bad.way(71, &a), bad.way(72, &b));
    bad.lanelet(77, &[l], &[wa, wb]);
    bad.write(&root.join("maps/BAD.osm"));
    std::fs::write(root.join("maps/BROKEN.osm"), "<osm><node").expect("write");
    let mut files = Vec::new();
    // BROKEN has no track files: its failure is reported, nothing else.
    for location in ["BAD", "GOOD"] {
        let tracks = root.join("recorded_trackfiles").join(location);
        std::fs::create_dir_all(&tracks).expect("tracks");
        let file = tracks.join("vehicle_tracks_000.csv");
        std::fs::write(&file, vehicle_rows()).expect("write");
        files.push(file);
    }
    let (options, failures) =
        ReadOptions::for_dir_lenient(root, DatasetKind::Interaction, None).expect("lists");
    assert_eq!(failures.len(), 2, "{failures:?}");
    let locations = options.locations.as_ref().expect("maps");
    assert_eq!(locations.locations(), vec!["GOOD".to_string()]);
    let failed: Vec<String> = locations.failed().into_iter().map(|f| f.0).collect();
    assert_eq!(failed, vec!["BAD".to_string(), "BROKEN".to_string()]);
    // The batch goes on: the good location reads, the bad one's file fails by
    // itself, naming its map and why.
    let (partial, listed) =
        ReadOptions::for_dir_partial_at(root, DatasetKind::Interaction, None, GeoOrigin::default())
            .expect("one map is left");
    assert_eq!(listed.len(), 2);
    let scenarios = std::sync::atomic::AtomicUsize::new(0);
    let outcome =
        dataset::for_each_file(&files, DatasetKind::Interaction, &partial, false, |_, s| {
            scenarios.fetch_add(s.len(), std::sync::atomic::Ordering::Relaxed);
        });
    assert_eq!(scenarios.into_inner(), 2, "GOOD's two windows");
    assert_eq!(outcome.len(), 1, "{outcome:?}");
    assert_eq!(outcome[0].file, files[0]);
    match &outcome[0].error.kind {
        ErrorKind::MapFailed {
            location,
            map,
            reason,
        } => {
            assert_eq!(location, "BAD");
            assert!(map.ends_with("maps/BAD.osm"), "{}", map.display());
            assert!(reason.contains("lanelet 77"), "{reason}");
        }
        other => panic!("{other:?}"),
    }
    let text = outcome[0].error.to_string();
    assert!(
        text.starts_with("no map for location 'BAD': its map failed to load: "),
        "{text}"
    );
    let good = dataset::read_file(&files[1], DatasetKind::Interaction, &partial).expect("GOOD");
    assert_eq!(good.len(), 2);
    // With every map failing, no location is left: an error listing them.
    std::fs::remove_file(root.join("maps/GOOD.osm")).expect("rm");
    let e =
        ReadOptions::for_dir_partial_at(root, DatasetKind::Interaction, None, GeoOrigin::default())
            .expect_err("no map left");
    let text = e.to_string();
    assert!(text.contains("every map failed to load (2)"), "{text}");
    assert!(
        text.contains("BAD.osm") && text.contains("BROKEN.osm"),
        "{text}"
    );
}
