//! A timestamp outlier is blamed on its own frame (or row), at its own line:
//! INTERACTION track files and Argoverse 1 CSVs.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use scene::dataset::{self, ReadOptions};
use scene::{DatasetKind, Location};

/// A Lanelet2 map of one straight lane along +x near (0, 0).
const ROAD_OSM: &str = "<?xml version='1.0' encoding='UTF-8'?>
<osm version='0.6'>
  <node id='1' lat='0.0' lon='0.0'/>
  <node id='2' lat='0.0' lon='0.001'/>
  <node id='3' lat='0.00003165' lon='0.0'/>
  <node id='4' lat='0.00003165' lon='0.001'/>
  <way id='10'><nd ref='1'/><nd ref='2'/></way>
  <way id='11'><nd ref='3'/><nd ref='4'/></way>
  <relation id='20'>
    <member type='way' ref='11' role='left'/>
    <member type='way' ref='10' role='right'/>
    <tag k='type' v='lanelet'/><tag k='subtype' v='road'/>
  </relation>
</osm>
";

/// Vehicles 1 (frames 1..=60) then 2 (frames 1..=60) at `(frame - 1) × 100`
/// ms, with `time(track, frame)` overriding; vehicle 1's frame f is on line
/// f + 1, vehicle 2's on line f + 61.
fn track_file(root: &Path, time: impl Fn(i64, i64) -> Option<i64>) -> PathBuf {
    std::fs::create_dir_all(root.join("maps")).expect("maps");
    std::fs::write(root.join("maps/ROAD.osm"), ROAD_OSM).expect("map");
    let dir = root.join("recorded_trackfiles/ROAD");
    std::fs::create_dir_all(&dir).expect("dir");
    let mut s =
        String::from("track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,psi_rad,length,width\n");
    for track in [1, 2] {
        for f in 1..=60 {
            let ms = time(track, f).unwrap_or((f - 1) * 100);
            let _ = writeln!(
                s,
                "{track},{f},{ms},car,{:.1},{}.75,10.0,0.0,0.0,4.5,1.8",
                f as f64,
                track * 3 - 2
            );
        }
    }
    let file = dir.join("vehicle_tracks_000.csv");
    std::fs::write(&file, s).expect("write");
    file
}

fn read(root: &Path, file: &Path) -> scene::SceneError {
    let options = ReadOptions::for_dir(root, DatasetKind::Interaction, None).expect("maps");
    dataset::read_file(file, DatasetKind::Interaction, &options).expect_err("refused")
}

#[test]
fn a_late_timestamp_is_blamed_on_its_own_frame_and_line() {
    let dir = tempfile::tempdir().expect("tmp");
    // Frame 5 of both vehicles at 9 s instead of 0.4 s. As found: "timestamp of
    // frame 6 (0.5 s) does not increase", for the whole file, no line.
    let file = track_file(dir.path(), |_, f| (f == 5).then_some(9000));
    let e = read(dir.path(), &file);
    assert_eq!(e.file, file);
    assert_eq!(e.location, Location::Line(6), "{e}");
    let text = e.to_string();
    assert!(
        text.contains("timestamp_ms 9000 of frame 5 is out of order: frame 6 after it has 500"),
        "{text}"
    );
    assert!(text.contains("at about 400 ms"), "{text}");
}

#[test]
fn an_early_timestamp_is_blamed_on_its_own_frame_and_line() {
    let dir = tempfile::tempdir().expect("tmp");
    // Frame 30 of both vehicles at 0 ms: frame 30, line 31 (as found: no line).
    let file = track_file(dir.path(), |_, f| (f == 30).then_some(0));
    let e = read(dir.path(), &file);
    assert_eq!(e.location, Location::Line(31), "{e}");
    assert!(
        e.to_string()
            .contains("timestamp_ms 0 of frame 30 is out of order: frame 29 before it has 2800"),
        "{e}"
    );
}

#[test]
fn rows_of_one_frame_that_disagree_blame_the_outlier_row() {
    let dir = tempfile::tempdir().expect("tmp");
    // Vehicle 1's row of frame 5 (line 6, first in the file) says 9 s, vehicle
    // 2's (line 66) says 0.4 s like the other frames. As found, the right row
    // (line 66) was blamed.
    let file = track_file(dir.path(), |t, f| (t == 1 && f == 5).then_some(9000));
    let e = read(dir.path(), &file);
    assert_eq!(e.location, Location::Line(6), "{e}");
    let text = e.to_string();
    assert!(
        text.contains("frame 5 has timestamp_ms 9000 here, other rows say 400 (line 66)"),
        "{text}"
    );
    // The other way round: vehicle 2's row is the outlier, at its own line.
    let file = track_file(dir.path(), |t, f| (t == 2 && f == 5).then_some(9000));
    let e = read(dir.path(), &file);
    assert_eq!(e.location, Location::Line(66), "{e}");
    assert!(e.to_string().contains("other rows say 400 (line 6)"), "{e}");
}

#[test]
fn an_argoverse_1_timestamp_outlier_is_named_with_its_line() {
    let dir = tempfile::tempdir().expect("tmp");
    let mut s = String::from(scene::av1::CSV_HEADER);
    for k in 0..50 {
        let t = 315_969_000.0 + 0.1 * k as f64;
        let _ = writeln!(s, "{t:.3},A,AGENT,{k}.0,0.0,PIT");
        // One OTHERS row 0.05 s off the step it belongs to (line 2k + 3).
        let t2 = if k == 17 { t + 0.05 } else { t };
        let _ = writeln!(s, "{t2:.3},B,OTHERS,{k}.0,3.0,PIT");
    }
    let file = dir.path().join("1.csv");
    std::fs::write(&file, s).expect("write");
    let e = scene::av1::read_scenario(&file, None).expect_err("51 timestamps");
    // As found: "51 distinct timestamps, expected at most 50", no line.
    assert_eq!(e.location, Location::Line(37), "{e}");
    assert!(
        e.to_string()
            .contains("TIMESTAMP 315969001.75 (step 19 of 51) is on only 1 row(s)"),
        "{e}"
    );
}
