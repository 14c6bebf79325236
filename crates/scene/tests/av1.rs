//! Argoverse 1: the hand-made vector map (graph, attributes, spatial queries), the
//! bad map files, the bad CSV cases, and a folder scan with one bad file.

use std::path::{Path, PathBuf};

use scene::av1::{self, MapSet};
use scene::dataset::{self, ReadOptions};
use scene::{DatasetKind, ErrorKind, Location, Point2, TrackCategory, TurnDirection};

fn fixtures() -> PathBuf {
    common::manifest_dir(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

/// 1-based line of the first line of `file` containing `marker`.
fn line_of(file: &Path, marker: &str) -> usize {
    let text = std::fs::read_to_string(file).expect("fixture");
    text.lines()
        .position(|l| l.contains(marker))
        .expect("marker")
        + 1
}

#[test]
fn hand_made_map_graph_and_attributes() {
    let maps = MapSet::load_dir(&fixtures().join("av1_maps")).expect("maps");
    assert_eq!(maps.cities(), vec!["TOY"]);
    let map = maps.get("TOY").expect("TOY");
    assert_eq!(map.len(), 5);
    let idx = |id| map.index_of(id).expect("lane");
    let (l100, l101, l102, l103, l104) = (idx(100), idx(101), idx(102), idx(103), idx(104));
    let lane = map.lane(l100);
    assert_eq!(
        lane.centerline,
        vec![
            Point2::new(0.0, 3.8),
            Point2::new(10.0, 3.8),
            Point2::new(20.0, 3.8)
        ]
    );
    assert_eq!(lane.length_m, 20.0);
    assert_eq!(lane.right_neighbor, Some(l101));
    assert_eq!(lane.left_neighbor, None);
    assert_eq!(lane.successors, vec![l102]);
    assert_eq!(lane.predecessors, vec![l104]);
    assert_eq!(map.lane(l101).left_neighbor, Some(l100));
    assert_eq!(map.lane(l101).successors, vec![l103]);
    let turn = map.lane(l103);
    assert!(turn.is_intersection && turn.has_traffic_control);
    assert_eq!(turn.turn_direction, TurnDirection::Right);
    assert_eq!(turn.predecessors, vec![l101]);
    assert!(!map.lane(l102).is_intersection);
    // 102 -> 999 is reported, not followed.
    assert!(map.lane(l102).successors.is_empty());
    assert_eq!(map.dangling_links().len(), 1);
    let d = &map.dangling_links()[0];
    assert_eq!((d.from, d.relation, d.to), (102, "successor", 999));
}

#[test]
fn hand_made_map_spatial_queries() {
    let maps = MapSet::load_dir(&fixtures().join("av1_maps")).expect("maps");
    let map = maps.get("TOY").expect("TOY");
    let idx = |id| map.index_of(id).expect("lane");
    // Between the two eastbound lanes at x = 5: 100 is 1.8 m away, 101 is 2.0 m.
    let near = map.lanes_within(Point2::new(5.0, 2.0), 2.5);
    assert_eq!(near.len(), 2);
    assert_eq!(near[0].0, idx(100));
    assert!((near[0].1 - 1.8).abs() < 1e-12);
    assert_eq!(near[1].0, idx(101));
    assert!((near[1].1 - 2.0).abs() < 1e-12);
    assert!(map.lanes_within(Point2::new(5.0, 2.0), 1.0).is_empty());
    // Lane 104's endpoint (0, 3.8) is shared with 100.
    let at_joint: Vec<usize> = map
        .lanes_within(Point2::new(0.0, 3.8), 0.0)
        .into_iter()
        .map(|x| x.0)
        .collect();
    assert_eq!(at_joint, vec![idx(100), idx(104)]);
    // A box around the turn lane only.
    assert_eq!(
        map.lanes_in_box(Point2::new(27.0, -13.0), Point2::new(30.0, -5.0)),
        vec![idx(103)]
    );
    // A box crossing lane 102's straight segment without containing any vertex.
    assert_eq!(
        map.lanes_in_box(Point2::new(24.0, 3.0), Point2::new(25.0, 4.0)),
        vec![idx(102)]
    );
    // A box inside the AABB of lane 103 but away from its centerline.
    assert_eq!(
        map.lanes_in_box(Point2::new(21.0, -12.0), Point2::new(22.0, -11.0)),
        Vec::<usize>::new()
    );
    assert!(
        map.lanes_in_box(Point2::new(1.0, 1.0), Point2::new(0.0, 0.0))
            .is_empty()
    );
}

#[test]
fn bad_map_files_give_their_errors() {
    let dir = fixtures().join("av1_bad_maps");
    let file = |name: &str| dir.join(format!("pruned_argoverse_{name}_1_vector_map.xml"));
    type Check = Box<dyn Fn(&ErrorKind) -> bool>;
    let cases: Vec<(&str, &str, Check)> = vec![
        (
            "DANGLING_ND",
            "ref=\"77\"",
            Box::new(|k| matches!(k, ErrorKind::Dangling { what: "nd", id } if id == "77")),
        ),
        (
            "ONE_NODE_WAY",
            "lane_id=\"104\"",
            Box::new(|k| matches!(k, ErrorKind::Invalid(m) if m.contains("1 node(s)"))),
        ),
        (
            "NON_NUMERIC",
            "3O.0",
            Box::new(
                |k| matches!(k, ErrorKind::BadNumber { column, value } if column == "x" && value == "3O.0"),
            ),
        ),
        (
            "UNKNOWN_ELEMENT",
            "<relation",
            Box::new(
                |k| matches!(k, ErrorKind::Unknown { what: "element", name } if name == "relation"),
            ),
        ),
        (
            "DUPLICATE_LANE",
            "<way lane_id=\"102\">\n    <tag k=\"has_traffic_control\" v=\"False\" />\n    <tag k=\"turn_direction\" v=\"NONE\" />\n    <tag k=\"is_intersection\" v=\"False\" />\n    <tag k=\"l_neighbor_id\" v=\"None\" />\n    <tag k=\"r_neighbor_id\" v=\"None\" />\n    <nd ref=\"11\"",
            Box::new(|k| matches!(k, ErrorKind::DuplicateId { what: "lane", .. })),
        ),
        (
            "UNKNOWN_TAG",
            "speed_limit",
            Box::new(
                |k| matches!(k, ErrorKind::Unknown { what: "tag key", name } if name == "speed_limit"),
            ),
        ),
        (
            "BAD_BOOL",
            "v=\"yes\"",
            Box::new(|k| matches!(k, ErrorKind::Invalid(m) if m.contains("True or False"))),
        ),
        (
            "MISSING_TAG",
            "lane_id=\"101\"",
            Box::new(
                |k| matches!(k, ErrorKind::MissingColumn(c) if c == "tag is_intersection of lane 101"),
            ),
        ),
        (
            "NAN_COORDINATE",
            "y=\"nan\"",
            Box::new(|k| matches!(k, ErrorKind::NonFinite { column, .. } if column == "y")),
        ),
    ];
    for (name, marker, check) in cases {
        let path = file(name);
        let err = av1::read_map(&path).expect_err(name);
        assert!(check(&err.kind), "{name}: {err}");
        assert_eq!(err.file, path);
        // The duplicate is reported where the second way starts; the marker for it
        // spans several lines, so compare with that way's first line.
        let marker_line = marker.lines().next().expect("marker");
        let expected = if name == "DUPLICATE_LANE" {
            let text = std::fs::read_to_string(&path).expect("fixture");
            text.lines()
                .enumerate()
                .filter(|(_, l)| l.contains(marker_line))
                .nth(1)
                .expect("second")
                .0
                + 1
        } else {
            line_of(&path, marker_line)
        };
        assert_eq!(err.location, Location::Line(expected), "{name}: {err}");
        let text = err.to_string();
        assert!(
            text.ends_with(&format!("{})", path.display())),
            "file named last: {text}"
        );
    }
    let err = av1::read_map(&file("TRUNCATED")).expect_err("truncated");
    assert!(matches!(&err.kind, ErrorKind::Truncated(_)), "{err}");
    // A map directory with a bad file fails as a whole, naming that file.
    let err = MapSet::load_dir(&dir).expect_err("bad dir");
    assert!(err.file.starts_with(&dir));

    // Two maps of one city: the second is a failure naming both files, never a
    // silent replacement.
    let two = tempfile::tempdir().expect("tempdir");
    let map = fixtures().join("av1_maps/pruned_argoverse_TOY_10001_vector_map.xml");
    for name in [
        "pruned_argoverse_TOY_10001_vector_map.xml",
        "pruned_argoverse_TOY_10002_vector_map.xml",
    ] {
        std::fs::copy(&map, two.path().join(name)).expect("copy");
    }
    let (maps, failures) = MapSet::load_dir_lenient(two.path()).expect("lists");
    assert_eq!(maps.len(), 1);
    assert_eq!(failures.len(), 1);
    let text = failures[0].to_string();
    assert!(
        failures[0]
            .file
            .ends_with("pruned_argoverse_TOY_10002_vector_map.xml")
            && text.contains("TOY_10001_vector_map.xml"),
        "{text}"
    );
    assert!(MapSet::load_dir(two.path()).is_err());
}

/// A valid Argoverse 1 CSV: `steps` timestamps 0.1 s apart, an AGENT, an AV and one
/// OTHERS track that is missing at every third step.
fn toy_csv(steps: usize, city: &str) -> String {
    let mut s = String::from("TIMESTAMP,TRACK_ID,OBJECT_TYPE,X,Y,CITY_NAME\n");
    for k in 0..steps {
        let t = 315_971_499.0 + 0.1 * k as f64;
        s += &format!(
            "{t},00000000-0000-0000-0000-000000000000,AV,{},{},{city}\n",
            100.0 + k as f64,
            5.0
        );
        s += &format!("{t},agent-1,AGENT,{},{},{city}\n", 1.0 * k as f64, 0.5);
        if k % 3 != 0 {
            s += &format!("{t},other-7,OTHERS,{},{},{city}\n", 50.0, 0.1 * k as f64);
        }
    }
    s
}

fn parse(text: &str) -> scene::Result<scene::Scenario> {
    av1::parse_scenario(Path::new("case.csv"), text.as_bytes(), None)
}

#[test]
fn toy_csv_loads_with_missing_steps_kept_missing() {
    let s = parse(&toy_csv(50, "PIT")).expect("valid");
    assert_eq!(s.tracks.len(), 3);
    let other = s.tracks.iter().find(|t| t.id == "other-7").expect("other");
    assert_eq!(other.position(0), None);
    assert_eq!(other.position(1), Some(Point2::new(50.0, 0.1)));
    assert_eq!(other.observed_count(), 50 - 17);
    assert!(!other.valid_mask()[3]);
    assert_eq!(s.focal_track().category, TrackCategory::Focal);
    let av = s
        .tracks
        .iter()
        .find(|t| t.category == TrackCategory::Av)
        .expect("AV");
    assert_eq!(av.position(49), Some(Point2::new(149.0, 5.0)));
}

#[test]
fn bad_csv_cases_give_their_errors() {
    let good = toy_csv(50, "PIT");
    let line = |n: usize| Location::Line(n);
    let nth_line = |text: &str, marker: &str| {
        text.lines()
            .position(|l| l.contains(marker))
            .expect("marker")
            + 1
    };

    let missing = good.replacen("CITY_NAME", "CITY", 1);
    let e = parse(&missing).expect_err("missing column");
    assert_eq!(
        (e.kind, e.location),
        (ErrorKind::MissingColumn("CITY_NAME".into()), line(1))
    );

    let bad_number = good.replacen("agent-1,AGENT,5,", "agent-1,AGENT,5x,", 1);
    let e = parse(&bad_number).expect_err("bad number");
    assert_eq!(
        e.kind,
        ErrorKind::BadNumber {
            column: "X".into(),
            value: "5x".into()
        }
    );
    assert_eq!(e.location, line(nth_line(&bad_number, "5x,")));

    let nan = good.replacen("agent-1,AGENT,7,0.5", "agent-1,AGENT,7,NaN", 1);
    let e = parse(&nan).expect_err("nan");
    assert!(
        matches!(e.kind, ErrorKind::NonFinite { ref column, .. } if column == "Y"),
        "{e}"
    );
    assert_eq!(e.location, line(nth_line(&nan, "NaN")));
    let inf = good.replacen("agent-1,AGENT,7,0.5", "agent-1,AGENT,inf,0.5", 1);
    assert!(matches!(
        parse(&inf).expect_err("inf").kind,
        ErrorKind::NonFinite { .. }
    ));

    let no_agent = good.replace(",AGENT,", ",OTHERS,");
    assert_eq!(
        parse(&no_agent).expect_err("no agent").kind,
        ErrorKind::AgentCount(0)
    );
    let two_agents = good.replace("other-7,OTHERS", "other-7,AGENT");
    assert_eq!(
        parse(&two_agents).expect_err("two agents").kind,
        ErrorKind::AgentCount(2)
    );

    assert_eq!(parse("").expect_err("empty").kind, ErrorKind::Empty);
    assert_eq!(
        parse("TIMESTAMP,TRACK_ID,OBJECT_TYPE,X,Y,CITY_NAME\n")
            .expect_err("header only")
            .kind,
        ErrorKind::Empty
    );

    // Cut in the middle of a line.
    let cut = &good[..good.len() / 2];
    let cut = &cut[..cut.rfind(',').expect("comma")];
    let e = parse(cut).expect_err("truncated line");
    assert!(matches!(e.kind, ErrorKind::Truncated(_)), "{e}");
    assert_eq!(e.location, line(cut.lines().count()));
    // Cut at a line boundary: too few timestamps.
    let lines: Vec<&str> = good.lines().collect();
    let short = lines[..lines.len() / 2].join("\n");
    let e = parse(&short).expect_err("truncated file");
    assert!(
        matches!(e.kind, ErrorKind::Truncated(ref m) if m.contains("distinct timestamps")),
        "{e}"
    );

    let unknown_type = good.replacen("other-7,OTHERS", "other-7,BICYCLE", 1);
    assert!(matches!(
        parse(&unknown_type).expect_err("type").kind,
        ErrorKind::Unknown {
            what: "OBJECT_TYPE",
            ..
        }
    ));
    let dup = format!("{good}315971499,agent-1,AGENT,0,0.5,PIT\n");
    assert!(
        matches!(parse(&dup).expect_err("dup").kind, ErrorKind::Invalid(ref m) if m.contains("twice"))
    );
    let two_cities = good.replacen(",PIT\n", ",MIA\n", 1);
    assert!(
        matches!(parse(&two_cities).expect_err("city").kind, ErrorKind::Invalid(ref m) if m.contains("CITY_NAME"))
    );
    // Timestamps in nanoseconds (steps of 1e8) would load with every speed ~0.
    let mut ns = String::from("TIMESTAMP,TRACK_ID,OBJECT_TYPE,X,Y,CITY_NAME\n");
    for k in 0..50u64 {
        ns += &format!(
            "{},agent-1,AGENT,{k},0.5,PIT\n",
            315_971_499_000_000_000 + k * 100_000_000
        );
    }
    let e = parse(&ns).expect_err("nanoseconds");
    assert!(
        matches!(e.kind, ErrorKind::Invalid(ref m) if m.contains("TIMESTAMP steps by") && m.contains("another unit")),
        "{e}"
    );
    // A UTF-8 byte-order mark before the header is accepted, as by every reader.
    let bom = format!("\u{feff}{good}");
    assert_eq!(parse(&bom).expect("BOM").tracks.len(), 3);

    let gap = good.replace("agent-1,AGENT,10,0.5", "agent-9,OTHERS,10,0.5");
    assert!(matches!(
        parse(&gap).expect_err("focal gap").kind,
        ErrorKind::FocalIncomplete { missing: 1, .. }
    ));

    // Unknown city with maps loaded.
    let maps = MapSet::load_dir(&fixtures().join("av1_maps")).expect("maps");
    let e =
        av1::parse_scenario(Path::new("case.csv"), good.as_bytes(), Some(&maps)).expect_err("city");
    assert_eq!(
        e.kind,
        ErrorKind::UnknownCity {
            city: "PIT".into(),
            known: "TOY".into()
        }
    );
    // With no map loaded at all, the message says so (not "maps loaded: ").
    let e = av1::parse_scenario(
        Path::new("case.csv"),
        good.as_bytes(),
        Some(&MapSet::default()),
    )
    .expect_err("no maps");
    assert!(
        e.to_string()
            .contains("no map loaded: none in the map folder, or each failed to load"),
        "{e}"
    );
    let toy = toy_csv(50, "TOY");
    let s =
        av1::parse_scenario(Path::new("case.csv"), toy.as_bytes(), Some(&maps)).expect("TOY city");
    let shared = maps.get("TOY").expect("TOY");
    assert!(
        std::sync::Arc::ptr_eq(s.map.as_ref().expect("map"), shared),
        "one map per city, shared"
    );
}

#[test]
fn folder_scan_reports_exactly_the_bad_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    for k in 0..6 {
        std::fs::write(dir.path().join(format!("{k}.csv")), toy_csv(50, "PIT")).expect("write");
    }
    std::fs::write(
        dir.path().join("3.csv"),
        toy_csv(50, "PIT").replace(",AGENT,", ",OTHERS,"),
    )
    .expect("write");
    std::fs::write(dir.path().join("notes.txt"), "not data").expect("write");
    assert_eq!(
        dataset::detect(dir.path()).expect("detect"),
        DatasetKind::Av1
    );
    let files = dataset::list_files(dir.path(), DatasetKind::Av1).expect("list");
    assert_eq!(files.len(), 6);
    let ok = std::sync::atomic::AtomicUsize::new(0);
    let failures = dataset::for_each_file(
        &files,
        DatasetKind::Av1,
        &ReadOptions::default(),
        false,
        |_, s| {
            ok.fetch_add(s.len(), std::sync::atomic::Ordering::Relaxed);
        },
    );
    assert_eq!(ok.into_inner(), 5);
    assert_eq!(failures.len(), 1);
    assert_eq!(failures[0].file, dir.path().join("3.csv"));
    assert_eq!(failures[0].error.kind, ErrorKind::AgentCount(0));
}
