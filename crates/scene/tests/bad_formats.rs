//! Bad Argoverse 2 and CommonRoad input: each gives a typed error naming the file.
//! Built from the real sample files where they are present (skips otherwise).

use std::path::PathBuf;

use scene::commonroad::{self, WindowOptions};
use scene::{ErrorKind, LaneType, Location, av2};

fn data_dir(sub: &str) -> Option<PathBuf> {
    let dir = common::manifest_dir(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(sub);
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!("SKIP: {} not found", dir.display());
        None
    }
}

fn av2_sample() -> Option<(PathBuf, PathBuf)> {
    let dir = data_dir("argoverse2")?.join("0a0a2bb7-c4f4-44cd-958a-9ee15cb34aca");
    Some((
        dir.join("scenario_0a0a2bb7-c4f4-44cd-958a-9ee15cb34aca.parquet"),
        dir.join("log_map_archive_0a0a2bb7-c4f4-44cd-958a-9ee15cb34aca.json"),
    ))
}

#[test]
fn argoverse2_bad_files() {
    let Some((parquet, map)) = av2_sample() else {
        return;
    };
    let tmp = tempfile::tempdir().expect("tempdir");
    let name = |n: &str| tmp.path().join(format!("scenario_{n}.parquet"));
    let map_for = |n: &str| tmp.path().join(format!("log_map_archive_{n}.json"));
    let bytes = std::fs::read(&parquet).expect("parquet");
    let json = std::fs::read_to_string(&map).expect("json");

    std::fs::write(name("empty"), b"").expect("write");
    std::fs::write(map_for("empty"), &json).expect("write");
    let e = av2::read_scenario(&name("empty")).expect_err("empty");
    assert_eq!(e.kind, ErrorKind::Empty);
    assert_eq!(e.file, name("empty"));

    std::fs::write(name("cut"), &bytes[..bytes.len() / 2]).expect("write");
    std::fs::write(map_for("cut"), &json).expect("write");
    let e = av2::read_scenario(&name("cut")).expect_err("truncated");
    assert!(
        matches!(e.kind, ErrorKind::Invalid(ref m) if m.starts_with("parquet")),
        "{e}"
    );

    std::fs::write(name("nomap"), &bytes).expect("write");
    let e = av2::read_scenario(&name("nomap")).expect_err("no map");
    assert!(matches!(e.kind, ErrorKind::Io(_)), "{e}");
    assert_eq!(e.file, map_for("nomap"));

    std::fs::write(name("badjson"), &bytes).expect("write");
    let broken = json.replacen("\"successors\"", "\"successors\" 7", 1);
    std::fs::write(map_for("badjson"), &broken).expect("write");
    let e = av2::read_scenario(&name("badjson")).expect_err("bad json");
    assert!(
        matches!(e.kind, ErrorKind::Invalid(ref m) if m.starts_with("JSON")),
        "{e}"
    );
    assert!(matches!(e.location, Location::Line(1)), "{e}");

    std::fs::write(name("lanetype"), &bytes).expect("write");
    std::fs::write(
        map_for("lanetype"),
        json.replacen("\"VEHICLE\"", "\"TRAM\"", 1),
    )
    .expect("write");
    let e = av2::read_scenario(&name("lanetype")).expect_err("lane type");
    assert!(
        matches!(
            e.kind,
            ErrorKind::Unknown {
                what: "lane_type",
                ..
            }
        ),
        "{e}"
    );

    // A segment without its successors (av2-api reads the field of every one).
    let mut value: serde_json::Value = serde_json::from_str(&json).expect("json");
    if let Some(lane) = value["lane_segments"]
        .as_object_mut()
        .and_then(|lanes| lanes.values_mut().next())
    {
        lane.as_object_mut().expect("lane").remove("successors");
    }
    std::fs::write(name("nosucc"), &bytes).expect("write");
    std::fs::write(map_for("nosucc"), value.to_string()).expect("write");
    let e = av2::read_scenario(&name("nosucc")).expect_err("no successors");
    assert!(
        e.to_string().contains("lacks the field 'successors'"),
        "{e}"
    );

    // A UTF-8 byte-order mark before the JSON is accepted.
    std::fs::write(name("bom"), &bytes).expect("write");
    std::fs::write(map_for("bom"), format!("\u{feff}{json}")).expect("write");
    let s = av2::read_scenario(&name("bom")).expect("BOM");
    assert!(!s.map.expect("map").lanes().is_empty());

    // Without a centerline the reader computes it from the boundaries.
    let mut value: serde_json::Value = serde_json::from_str(&json).expect("json");
    for lane in value["lane_segments"]
        .as_object_mut()
        .expect("lanes")
        .values_mut()
    {
        lane.as_object_mut().expect("lane").remove("centerline");
    }
    std::fs::write(name("nocl"), &bytes).expect("write");
    std::fs::write(map_for("nocl"), value.to_string()).expect("write");
    let s = av2::read_scenario(&name("nocl")).expect("computed centerlines");
    let with = av2::read_scenario(&parquet).expect("original");
    let (a, b) = (s.map.expect("map"), with.map.expect("map"));
    assert_eq!(a.len(), b.len());
    for (x, y) in a.lanes().iter().zip(b.lanes()) {
        let (p, q) = (x.centerline[0], y.centerline[0]);
        assert!(p.distance(q) < 0.5, "lane {}: {p:?} vs {q:?}", x.id);
    }
}

#[test]
fn commonroad_lanelet_types_decide_lanes_and_features() {
    let Some(dir) = data_dir("commonroad") else {
        return;
    };
    let text = std::fs::read_to_string(dir.join("USA_Peach-4_8_T-1.xml")).expect("xml");
    let tmp = tempfile::tempdir().expect("tempdir");
    // The first lanelet (43349) gets the types given; the file has 79 lanelets.
    let first = text.find("<laneletType>urban</laneletType>").expect("type");
    let with_type = |kinds: &[&str]| {
        let types: String = kinds
            .iter()
            .map(|k| format!("<laneletType>{k}</laneletType>"))
            .collect();
        let body = format!(
            "{}{types}{}",
            &text[..first],
            &text[first + "<laneletType>urban</laneletType>".len()..]
        );
        commonroad::read_scene(&write_in(&tmp, &format!("{}.xml", kinds.join("_")), &body))
    };
    let scene = with_type(&["urban"]).expect("urban");
    let lane = scene.map.index_of(43349).expect("a lane");
    assert_eq!(scene.map.lane(lane).lane_type, LaneType::Vehicle);
    assert_eq!(scene.map.len(), 79);
    let crossing = with_type(&["crosswalk"]).expect("crosswalk");
    assert_eq!(crossing.map.index_of(43349), None, "a crosswalk is no lane");
    assert_eq!(crossing.map.len(), 78);
    let f = crossing
        .map
        .features()
        .iter()
        .find(|f| f.id == 43349)
        .expect("kept as a feature");
    assert!(
        f.closed && f.kind == "crosswalk" && f.points.len() >= 4,
        "{f:?}"
    );
    // Links to it from the other lanelets are dropped, not reported as broken.
    // (Lanelets 43350 and others name 43349 as predecessor or left neighbour.)
    assert_eq!(
        crossing.map.dangling_links(),
        scene.map.dangling_links(),
        "no new dangling links"
    );
    // Types are a set: the surroundings (urban) do not make a crosswalk a lane,
    // a use (busLane) does.
    let urban_crossing = with_type(&["urban", "crosswalk"]).expect("urban crosswalk");
    assert_eq!(urban_crossing.map.index_of(43349), None);
    let bus_stop = with_type(&["crosswalk", "busStop"]).expect("bus stop");
    let lane = bus_stop.map.index_of(43349).expect("a lane");
    assert_eq!(bus_stop.map.lane(lane).lane_type, LaneType::Bus);
    let bus = with_type(&["busLane"]).expect("bus lane");
    let lane = bus.map.index_of(43349).expect("a lane");
    assert_eq!(bus.map.lane(lane).lane_type, LaneType::Bus);
    let e = with_type(&["spaceway"]).expect_err("unknown type");
    assert_eq!(
        e.kind,
        ErrorKind::Unknown {
            what: "laneletType",
            name: "spaceway".into()
        }
    );
    assert!(matches!(e.location, Location::Line(17)), "{e}");
}

/// The CommonRoad sample folder, the text of `USA_US101-4_1_T-1.xml` and a temp
/// folder to write variants into; `None` (skip) without the shared data.
fn us101() -> Option<(PathBuf, String, tempfile::TempDir)> {
    let dir = data_dir("commonroad")?;
    let text = std::fs::read_to_string(dir.join("USA_US101-4_1_T-1.xml")).expect("xml");
    Some((dir, text, tempfile::tempdir().expect("tempdir")))
}

/// Writes `body` to `tmp/name` and returns the path.
fn write_in(tmp: &tempfile::TempDir, name: &str, body: &str) -> PathBuf {
    let p = tmp.path().join(name);
    std::fs::write(&p, body).expect("write");
    p
}

/// `text` without every `<NAME>…</NAME>` element.
fn without_element(text: &str, name: &str) -> String {
    let (open, close) = (format!("<{name}>"), format!("</{name}>"));
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(a) = rest.find(&open) {
        let b = a + rest[a..].find(&close).expect("closed") + close.len();
        out.push_str(&rest[..a]);
        rest = &rest[b..];
    }
    out.push_str(rest);
    out
}

#[test]
fn commonroad_optional_state_fields_and_out_of_range_times() {
    let Some((dir, text, tmp)) = us101() else {
        return;
    };
    let write = |name: &str, body: &str| write_in(&tmp, name, body);
    let full = commonroad::read_scenarios(&dir.join("USA_US101-4_1_T-1.xml"), &Default::default())
        .expect("sample");
    // The schema makes velocity and orientation optional: without them the
    // same tracks load, with no velocity (and no heading).
    let no_speed = write("no_velocity.xml", &without_element(&text, "velocity"));
    let scene = commonroad::read_scene(&no_speed).expect("no velocity");
    assert_eq!((scene.tracks.len(), scene.steps), (22, 101));
    let states = || scene.tracks.iter().flat_map(|t| t.states.iter().flatten());
    assert!(states().all(|s| s.velocity_mps.is_none() && s.heading_rad.is_some()));
    let windows = commonroad::read_scenarios(&no_speed, &Default::default()).expect("windows");
    assert_eq!(windows.len(), full.len());
    let bare = without_element(&without_element(&text, "velocity"), "orientation");
    let scene = commonroad::read_scene(&write("bare.xml", &bare)).expect("no orientation");
    assert!(
        scene
            .tracks
            .iter()
            .flat_map(|t| t.states.iter().flatten())
            .all(|s| s.velocity_mps.is_none() && s.heading_rad.is_none())
    );
    // An orientation interval through ±π (start 3.10, end −3.10) is centred
    // on π, not averaged to 0.
    let a9 = std::fs::read_to_string(dir.join("DEU_A9-3_1_T-1.xml")).expect("a9");
    let turned = a9.replacen(
        "<intervalStart>0.0011000000</intervalStart>\n        <intervalEnd>0.034700000</intervalEnd>",
        "<intervalStart>3.10</intervalStart>\n        <intervalEnd>-3.10</intervalEnd>",
        1,
    );
    assert_ne!(turned, a9, "the sample's first orientation interval");
    let scene = commonroad::read_scene(&write("turned.xml", &turned)).expect("turned");
    // A narrow interval whose ends are swapped is an error, not a turn-around.
    let swapped = a9.replacen(
        "<intervalStart>0.0011000000</intervalStart>\n        <intervalEnd>0.034700000</intervalEnd>",
        "<intervalStart>0.0347</intervalStart>\n        <intervalEnd>0.0011</intervalEnd>",
        1,
    );
    let e = commonroad::read_scene(&write("swapped.xml", &swapped)).expect_err("swapped");
    assert!(
        e.to_string()
            .contains("orientation interval runs backwards (0.0347 to 0.0011)"),
        "{e}"
    );
    let heading = scene
        .tracks
        .iter()
        .find_map(|t| {
            t.states[0]
                .and_then(|s| s.heading_rad)
                .filter(|h| h.abs() > 3.0)
        })
        .expect("a heading near ±π");
    assert!(
        (heading.abs() - std::f64::consts::PI).abs() < 1e-9,
        "{heading}"
    );

    // A time far beyond any recording is refused, not allocated.
    let first = text.find("<exact>0</exact>").expect("time 0");
    let huge = format!(
        "{}<exact>400000000</exact>{}",
        &text[..first],
        &text[first + "<exact>0</exact>".len()..]
    );
    let e = commonroad::read_scene(&write("huge.xml", &huge)).expect_err("huge time");
    assert!(e.to_string().contains("is not a step index"), "{e}");
    // So is a time step too small to cut windows with.
    let tiny = text.replacen("timeStepSize=\"0.1\"", "timeStepSize=\"1e-30\"", 1);
    let e = commonroad::read_scene(&write("tiny.xml", &tiny)).expect_err("tiny step");
    assert!(e.to_string().contains("timeStepSize"), "{e}");
}

#[test]
fn commonroad_bad_files() {
    let Some((dir, text, tmp)) = us101() else {
        return;
    };
    let write = |name: &str, body: &str| write_in(&tmp, name, body);
    let p = write("empty.xml", "");
    assert_eq!(
        commonroad::read_scene(&p).expect_err("empty").kind,
        ErrorKind::Empty
    );

    let p = write("cut.xml", &text[..text.len() / 3]);
    let e = commonroad::read_scene(&p).expect_err("cut");
    assert!(matches!(e.kind, ErrorKind::Truncated(_)), "{e}");
    assert_eq!(
        e.location,
        Location::Line(text[..text.len() / 3].lines().count()),
        "{e}"
    );

    let first_x = text.find("<x>").expect("x") + 3;
    let bad = format!(
        "{}12,5{}",
        &text[..first_x],
        &text[first_x + text[first_x..].find('<').expect("end")..]
    );
    let p = write("bad_number.xml", &bad);
    let e = commonroad::read_scene(&p).expect_err("bad number");
    assert_eq!(
        e.kind,
        ErrorKind::BadNumber {
            column: "x".into(),
            value: "12,5".into()
        }
    );
    let expected_line = bad[..first_x].lines().count();
    assert_eq!(e.location, Location::Line(expected_line), "{e}");

    let first_y = text.find("<y>").expect("y") + 3;
    let nan = format!(
        "{}NaN{}",
        &text[..first_y],
        &text[first_y + text[first_y..].find('<').expect("end")..]
    );
    let p = write("nan.xml", &nan);
    let e = commonroad::read_scene(&p).expect_err("nan");
    assert!(
        matches!(e.kind, ErrorKind::NonFinite { ref column, .. } if column == "y"),
        "{e}"
    );

    // A UTF-8 byte-order mark before the XML declaration is accepted.
    let p = write("bom.xml", &format!("\u{feff}{text}"));
    let with_bom = commonroad::read_scene(&p).expect("BOM");
    let plain = commonroad::read_scene(&dir.join("USA_US101-4_1_T-1.xml")).expect("plain");
    assert_eq!(with_bom.tracks.len(), plain.tracks.len());

    // A right bound given against the driving direction is refused, naming the
    // lanelet (its centerline would fold onto itself).
    let (a, b) = (
        text.find("<rightBound>").expect("rightBound") + "<rightBound>".len(),
        text.find("</rightBound>").expect("end"),
    );
    let points: Vec<&str> = text[a..b]
        .split("</point>")
        .filter(|p| p.contains("<point>"))
        .collect();
    let reversed_points: String = points
        .iter()
        .rev()
        .map(|p| format!("{p}</point>"))
        .collect();
    let reversed = format!("{}{reversed_points}\n    {}", &text[..a], &text[b..]);
    let p = write("reversed.xml", &reversed);
    let e = commonroad::read_scene(&p).expect_err("reversed bound");
    assert!(
        matches!(e.kind, ErrorKind::Invalid(ref m) if m.contains("lanelet 2: rightBound runs against leftBound")),
        "{e}"
    );

    // An obstacle type the format does not define is an error naming its line
    // (it made a track of unknown type that could never be focal, without a word).
    let spaceship = text.replacen("<type>car</type>", "<type>spaceship</type>", 1);
    let p = write("spaceship.xml", &spaceship);
    let e = commonroad::read_scene(&p).expect_err("unknown type");
    assert_eq!(
        e.kind,
        ErrorKind::Unknown {
            what: "obstacle type",
            name: "spaceship".into()
        }
    );
    assert!(matches!(e.location, Location::Line(_)), "{e}");

    // A time step given twice in one trajectory is an error naming the obstacle
    // and the line (it replaced a state without a word).
    let traj = text.find("<trajectory>").expect("a trajectory");
    let second = traj
        + text[traj..]
            .match_indices("<exact>2</exact>")
            .next()
            .expect("step 2")
            .0;
    let twice = format!(
        "{}<exact>1</exact>{}",
        &text[..second],
        &text[second + "<exact>2</exact>".len()..]
    );
    let p = write("twice.xml", &twice);
    let e = commonroad::read_scene(&p).expect_err("a step twice");
    assert!(e.to_string().contains("time step 1 of obstacle"), "{e}");
    assert!(
        matches!(e.location, Location::Line(l) if l > 1 && l <= twice[..second].lines().count()),
        "{e}"
    );

    let p = write("root.xml", "<scenario></scenario>");
    assert!(matches!(
        commonroad::read_scene(&p).expect_err("root").kind,
        ErrorKind::Unknown {
            what: "root element",
            ..
        }
    ));
    // A scene too short for a window gives no scenarios, not an error.
    let short = dir.join("USA_Lanker-1_1_T-1.xml");
    assert!(
        commonroad::read_scenarios(&short, &WindowOptions::default())
            .expect("short")
            .is_empty()
    );
    let shorter = WindowOptions {
        obs_s: 1.0,
        pred_s: 2.0,
        stride_s: 1.0,
    };
    assert!(
        !commonroad::read_scenarios(&short, &shorter)
            .expect("short windows")
            .is_empty()
    );
}
