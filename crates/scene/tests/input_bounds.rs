//! Bounded memory and checked inputs in every reader: INTERACTION track files
//! with far-apart frames, prediction-challenge files read case by case, and
//! Argoverse 2 map JSON through the same input checks as every other file
//! (FIFOs, devices, oversized files). Peak memory is measured in a child
//! process (its `VmHWM`), so other tests do not disturb it.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use scene::commonroad::{WindowOptions, windows};
use scene::dataset::{self, ReadOptions};
use scene::interaction;
use scene::{DatasetKind, ErrorKind, Location};

mod common;

/// A Lanelet2 map of one straight lane along +x near (0, 0).
const ROAD_OSM: &str = "<?xml version='1.0' encoding='UTF-8'?>
<osm version='0.6'>
  <node id='1' lat='0.0' lon='0.0'/>
  <node id='2' lat='0.0' lon='0.001'/>
  <node id='3' lat='0.00003165' lon='0.0'/>
  <node id='4' lat='0.00003165' lon='0.001'/>
  <way id='10'><nd ref='1'/><nd ref='2'/><tag k='type' v='line_thin'/></way>
  <way id='11'><nd ref='3'/><nd ref='4'/><tag k='type' v='line_thin'/></way>
  <relation id='20'>
    <member type='way' ref='11' role='left'/>
    <member type='way' ref='10' role='right'/>
    <tag k='type' v='lanelet'/><tag k='subtype' v='road'/>
  </relation>
</osm>
";

const HEADER: &str = "track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,psi_rad,length,width\n";

fn row(track: &str, frame: i64, ms: i64, x: f64) -> String {
    format!("{track},{frame},{ms},car,{x:.3},1.750,10.0,0.0,0.0,4.5,1.8\n")
}

/// `root/maps/ROAD.osm` and `root/recorded_trackfiles/ROAD/vehicle_tracks_000.csv`.
fn release(root: &Path, rows: &str) -> PathBuf {
    std::fs::create_dir_all(root.join("maps")).expect("maps");
    std::fs::write(root.join("maps/ROAD.osm"), ROAD_OSM).expect("map");
    let tracks = root.join("recorded_trackfiles/ROAD");
    std::fs::create_dir_all(&tracks).expect("tracks");
    let file = tracks.join("vehicle_tracks_000.csv");
    std::fs::write(&file, rows).expect("write");
    file
}

/// Vehicle 1 for frames 1..=60 (6 s at 10 Hz), then one row of vehicle 2 at `far`.
fn rows_with_far_frame(far: i64, far_ms: i64) -> String {
    let mut s = String::from(HEADER);
    for f in 1..=60 {
        s.push_str(&row("1", f, (f - 1) * 100, (f - 1) as f64));
    }
    s.push_str(&row("2", far, far_ms, 5.0));
    s
}

fn options(root: &Path) -> ReadOptions {
    ReadOptions::for_dir(root, DatasetKind::Interaction, None).expect("maps load")
}

fn ids(scenarios: &[scene::Scenario]) -> Vec<&str> {
    scenarios.iter().map(|s| s.id.as_str()).collect()
}

/// Runs `test` of this binary alone in a child process that reads `file` (of
/// the release at `root`) and reports its peak resident memory, kB; `None`
/// where `/proc` does not say.
fn child_peak_kb(test: &str, root: &Path, file: &Path) -> Option<(usize, u64)> {
    let exe = std::env::current_exe().expect("test binary");
    let out = Command::new(exe)
        .args(["--exact", test, "--nocapture", "--test-threads=1"])
        .env("SCENE_CHILD_ROOT", root)
        .env("SCENE_CHILD_FILE", file)
        .output()
        .expect("child runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "child failed: {}\n{stdout}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let field = |name: &str| {
        stdout
            .lines()
            .find_map(|l| l.split_once(name).map(|(_, v)| v))
            .and_then(|v| v.split_whitespace().next()?.parse::<u64>().ok())
    };
    Some((field("scenarios=")? as usize, field("peak_kb=")?))
}

/// In the child: read the file named by the parent, print the scenario count
/// and the peak resident memory. `false` in the parent.
fn run_as_child() -> bool {
    let (Some(root), Some(file)) = (
        std::env::var_os("SCENE_CHILD_ROOT"),
        std::env::var_os("SCENE_CHILD_FILE"),
    ) else {
        return false;
    };
    let (root, file) = (PathBuf::from(root), PathBuf::from(file));
    let scenarios = dataset::read_file(&file, DatasetKind::Interaction, &options(&root))
        .expect("the child reads");
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let peak = status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok());
    println!("scenarios={}", scenarios.len());
    if let Some(kb) = peak {
        println!("peak_kb={kb}");
    }
    true
}

#[test]
fn a_far_frame_id_reads_in_memory_proportional_to_the_rows() {
    if run_as_child() {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    // 61 rows; the last frame ~10^7 frames on (with a time that fits it). As
    // found: steps x tracks over the span, a 554 MB allocation.
    let far = 9_900_000;
    let file = release(dir.path(), &rows_with_far_frame(far, (far - 1) * 100));
    let scenarios =
        dataset::read_file(&file, DatasetKind::Interaction, &options(dir.path())).expect("reads");
    // Exactly the windows of the 60 recorded frames; the lone far row gives none.
    assert_eq!(ids(&scenarios), vec!["ROAD_000_t0_1", "ROAD_000_t10_1"]);
    assert!(scenarios.iter().all(|s| s.tracks.len() == 1));
    match child_peak_kb(
        "a_far_frame_id_reads_in_memory_proportional_to_the_rows",
        dir.path(),
        &file,
    ) {
        Some((n, kb)) => {
            assert_eq!(n, 2);
            eprintln!("peak resident memory reading 61 rows up to frame {far}: {kb} kB");
            assert!(kb < 100_000, "peak {kb} kB reading 61 rows");
        }
        None => eprintln!("no /proc/self/status here: peak memory not measured"),
    }
}

#[test]
fn a_frame_id_near_the_limit_still_gives_its_windows() {
    // Frame 10^12 (the largest integer frame_id read): as found, an error for
    // the whole file ("too many steps"); now the recorded frames give their windows.
    let dir = tempfile::tempdir().expect("tmp");
    let far = 1_000_000_000_000;
    let file = release(dir.path(), &rows_with_far_frame(far, (far - 1) * 100));
    let scenarios =
        dataset::read_file(&file, DatasetKind::Interaction, &options(dir.path())).expect("reads");
    assert_eq!(ids(&scenarios), vec!["ROAD_000_t0_1", "ROAD_000_t10_1"]);
    // A far frame whose time does not fit is refused at its own line.
    let file = release(dir.path(), &rows_with_far_frame(far, 6000));
    let e = dataset::read_file(&file, DatasetKind::Interaction, &options(dir.path()))
        .expect_err("time 6 s at frame 10^12");
    assert_eq!(e.location, Location::Line(62), "{e}");
    assert!(e.to_string().contains("of frame 1000000000000"), "{e}");
}

/// Drops every row whose frame is in `gap` (and shifts later frames by `shift`).
fn with_gap(text: &str, gap: std::ops::Range<i64>, shift: i64) -> String {
    let mut out = String::new();
    for (k, line) in text.lines().enumerate() {
        if k == 0 {
            out.push_str(line);
            out.push('\n');
            continue;
        }
        let mut fields: Vec<String> = line.split(',').map(str::to_string).collect();
        let frame: i64 = fields[1].parse().expect("frame");
        let ms: i64 = fields[2].parse().expect("ms");
        if gap.contains(&frame) {
            continue;
        }
        if frame >= gap.end {
            fields[1] = (frame + shift).to_string();
            fields[2] = (ms + shift * 100).to_string();
        }
        out.push_str(&fields.join(","));
        out.push('\n');
    }
    out
}

#[test]
fn sparse_windows_equal_the_dense_scenes_windows() {
    use scene::interaction_synth::{ReleaseSpec, write_release};
    let dir = tempfile::tempdir().expect("tmp");
    let spec = ReleaseSpec {
        vehicles_per_file: 12,
        pedestrians_per_file: 2,
        duration_s: 30.0,
        ..ReleaseSpec::default()
    };
    let stats = write_release(dir.path(), &spec).expect("release");
    let opts = options(dir.path());
    let locations = opts.locations.as_ref().expect("maps");
    let shapes = [
        WindowOptions::default(),
        WindowOptions {
            obs_s: 1.0,
            pred_s: 3.0,
            stride_s: 1.0,
        },
        WindowOptions {
            obs_s: 0.5,
            pred_s: 0.7,
            stride_s: 0.3,
        },
    ];
    let file = &stats.track_files[0];
    let text = std::fs::read_to_string(file).expect("read");
    // The generated file, one with a gap of 4.5 s in the middle, and one whose
    // later half starts 1.7 s (17 frames) later.
    let variants = [
        text.clone(),
        with_gap(&text, 100..145, 0),
        with_gap(&text, 150..151, 17),
    ];
    for (v, rows) in variants.iter().enumerate() {
        std::fs::write(file, rows).expect("write");
        for shape in &shapes {
            let sparse = interaction::read_scenarios(file, Some(locations), shape).expect("sparse");
            let scene = interaction::read_scene(file, Some(locations)).expect("dense");
            let dense = windows(&scene, file, shape);
            assert!(!dense.is_empty(), "variant {v}");
            assert_eq!(sparse.len(), dense.len(), "variant {v} {shape:?}");
            for (a, b) in sparse.iter().zip(&dense) {
                assert_eq!(a.id, b.id);
                assert_eq!(a.timestamps_s, b.timestamps_s, "{}", a.id);
                assert_eq!(
                    (a.obs_steps, a.pred_steps, a.focal, a.step_hz),
                    (b.obs_steps, b.pred_steps, b.focal, b.step_hz)
                );
                assert_eq!(a.tracks, b.tracks, "{}", a.id);
                assert_eq!(a.city, b.city);
            }
        }
    }
}

/// A prediction-challenge file of `cases` cases: case `c` has `tracks` vehicles
/// over `frames` frames each.
fn case_rows(cases: i64, tracks: i64, frames: i64) -> String {
    let mut s = String::from(
        "case_id,track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,psi_rad,length,width\n",
    );
    for c in 1..=cases {
        for t in 1..=tracks {
            for f in 1..=frames {
                let _ = writeln!(
                    s,
                    "{c}.0,{t},{f},{},car,{:.3},1.750,10.0,0.0,0.0,4.5,1.8",
                    f * 100,
                    f as f64
                );
            }
        }
    }
    s
}

fn challenge(root: &Path, rows: &str) -> PathBuf {
    std::fs::create_dir_all(root.join("maps")).expect("maps");
    std::fs::write(root.join("maps/ROAD.osm"), ROAD_OSM).expect("map");
    std::fs::create_dir_all(root.join("train")).expect("train");
    let file = root.join("train/ROAD_train.csv");
    std::fs::write(&file, rows).expect("write");
    file
}

#[test]
fn prediction_challenge_files_are_read_in_memory_of_one_case() {
    if run_as_child() {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    // 100,000 one-row cases (6 MB): as found, a dense scene was kept for every
    // case before any was cut (about 3 kB each, 300 MB in all).
    let file = challenge(dir.path(), &case_rows(100_000, 1, 1));
    match child_peak_kb(
        "prediction_challenge_files_are_read_in_memory_of_one_case",
        dir.path(),
        &file,
    ) {
        Some((n, kb)) => {
            assert_eq!(n, 0, "a one-row case has no vehicle in all 40 frames");
            eprintln!("peak resident memory reading 100,000 one-row cases: {kb} kB");
            assert!(kb < 60_000, "peak {kb} kB for a 6 MB file of one-row cases");
        }
        None => eprintln!("no /proc/self/status here: peak memory not measured"),
    }
    // Full cases still give one window per vehicle, in file order.
    std::fs::write(&file, case_rows(3, 2, 40)).expect("write");
    let s =
        dataset::read_file(&file, DatasetKind::Interaction, &options(dir.path())).expect("reads");
    assert_eq!(
        ids(&s),
        vec![
            "ROAD_train_c1_t0_1",
            "ROAD_train_c1_t0_2",
            "ROAD_train_c2_t0_1",
            "ROAD_train_c2_t0_2",
            "ROAD_train_c3_t0_1",
            "ROAD_train_c3_t0_2"
        ]
    );
}

#[test]
fn a_case_whose_rows_are_not_contiguous_is_refused_at_its_line() {
    let dir = tempfile::tempdir().expect("tmp");
    let rows = case_rows(3, 1, 40);
    let mut lines: Vec<&str> = rows.lines().collect();
    // Case 1's last row moved after case 2: line 81 of the new file.
    let moved = lines.remove(40);
    lines.insert(80, moved);
    let file = challenge(dir.path(), &(lines.join("\n") + "\n"));
    let e = dataset::read_file(&file, DatasetKind::Interaction, &options(dir.path()))
        .expect_err("case 1 again");
    assert_eq!(e.file, file);
    assert_eq!(e.location, Location::Line(81), "{e}");
    assert!(e.to_string().contains("case 1 appears again"), "{e}");
    // Case ids in any order, each contiguous, are fine.
    let mut blocks: Vec<&str> = rows.lines().skip(1).collect();
    blocks.rotate_left(40);
    let file = challenge(
        dir.path(),
        &format!("{}\n{}\n", HEADER_CASE, blocks.join("\n")),
    );
    let s = dataset::read_file(&file, DatasetKind::Interaction, &options(dir.path()))
        .expect("cases 2, 3, 1");
    assert_eq!(
        ids(&s),
        vec![
            "ROAD_train_c2_t0_1",
            "ROAD_train_c3_t0_1",
            "ROAD_train_c1_t0_1"
        ]
    );
}

const HEADER_CASE: &str =
    "case_id,track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,psi_rad,length,width";

/// Runs `f` on another thread; `None` if it has not returned after 10 s.
fn within_10_s<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> Option<T> {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(Duration::from_secs(10)).ok()
}

/// `dir/scenario_<id>.parquet` (a copy of a shared sample, where there is one)
/// beside `dir/log_map_archive_<id>.json` made by `make_map`.
fn av2_pair(dir: &Path, make_map: impl FnOnce(&Path)) -> Option<(PathBuf, PathBuf)> {
    let id = "0a1e6f0a-1817-4a98-b02e-db8c9327d151";
    let sample = common::shared_data(&format!("argoverse2/{id}/scenario_{id}.parquet"))?;
    let parquet = dir.join(format!("scenario_{id}.parquet"));
    std::fs::copy(sample, &parquet).expect("copy");
    let map = dir.join(format!("log_map_archive_{id}.json"));
    make_map(&map);
    Some((parquet, map))
}

fn mkfifo(path: &Path) -> bool {
    Command::new("mkfifo")
        .arg(path)
        .status()
        .is_ok_and(|s| s.success())
}

#[test]
fn a_fifo_as_the_argoverse_2_map_is_refused_not_waited_on() {
    let dir = tempfile::tempdir().expect("tmp");
    let fifo = dir.path().join("log_map_archive_x.json");
    if !mkfifo(&fifo) {
        eprintln!("mkfifo is not available: skipped");
        return;
    }
    let path = fifo.clone();
    let got = within_10_s(move || scene::av2::read_map(&path, "austin"));
    // Unblock a reader stuck in open() (the reader as found), then judge.
    if got.is_none() {
        let _ = std::fs::OpenOptions::new().write(true).open(&fifo);
    }
    let e = got
        .expect("read_map returns at once, without waiting on the FIFO")
        .expect_err("a FIFO is refused");
    assert_eq!(e.file, fifo);
    assert!(e.to_string().contains("not a regular file (a FIFO)"), "{e}");
    // Through the dataset reader, with a real scenario beside it.
    let Some((parquet, map)) = av2_pair(dir.path(), |m| assert!(mkfifo(m))) else {
        eprintln!("shared data absent: the scenario half skipped");
        return;
    };
    let p = parquet.clone();
    let got =
        within_10_s(move || dataset::read_file(&p, DatasetKind::Av2, &ReadOptions::default()));
    if got.is_none() {
        let _ = std::fs::OpenOptions::new().write(true).open(&map);
    }
    let e = got.expect("no hang").expect_err("refused");
    assert_eq!(e.file, map);
}

#[test]
fn a_link_to_dev_zero_as_the_argoverse_2_map_is_refused() {
    let dir = tempfile::tempdir().expect("tmp");
    let link = dir.path().join("log_map_archive_x.json");
    if std::os::unix::fs::symlink("/dev/zero", &link).is_err() {
        eprintln!("no symlinks here: skipped");
        return;
    }
    let path = link.clone();
    let e = within_10_s(move || scene::av2::read_map(&path, "austin"))
        .expect("returns at once")
        .expect_err("a device is refused");
    assert_eq!(e.file, link);
    assert!(
        e.to_string().contains("not a regular file (a device)"),
        "{e}"
    );
    if let Some((parquet, map)) = av2_pair(dir.path(), |m| {
        std::os::unix::fs::symlink("/dev/zero", m).expect("link");
    }) {
        let e = dataset::read_file(&parquet, DatasetKind::Av2, &ReadOptions::default())
            .expect_err("refused");
        assert_eq!(e.file, map);
        assert!(matches!(e.kind, ErrorKind::Io(_)), "{e}");
    }
}

#[test]
fn an_argoverse_2_map_over_its_cap_is_refused_before_reading() {
    let dir = tempfile::tempdir().expect("tmp");
    let big = dir.path().join("log_map_archive_big.json");
    // A sparse file: no disk used, 1 byte over the cap.
    let f = std::fs::File::create(&big).expect("create");
    f.set_len(dataset::MAX_AV2_MAP_BYTES + 1).expect("size");
    let e = scene::av2::read_map(&big, "austin").expect_err("too big");
    assert_eq!(e.file, big);
    assert!(e.to_string().contains("more than the limit"), "{e}");
}

#[test]
fn every_reader_refuses_a_fifo_by_name() {
    // Lanelet2, CommonRoad, Argoverse 1 maps and INTERACTION pedestrian files
    // all go through the same checks.
    let dir = tempfile::tempdir().expect("tmp");
    let names = [
        "pipe.osm",
        "pipe.xml",
        "pruned_argoverse_PIT_1_vector_map.xml",
        "pipe.csv",
    ];
    let fifos: Vec<PathBuf> = names.iter().map(|n| dir.path().join(n)).collect();
    if !fifos.iter().all(|f| mkfifo(f)) {
        eprintln!("mkfifo is not available: skipped");
        return;
    }
    let p = fifos.clone();
    let results = within_10_s(move || {
        vec![
            scene::lanelet2::read_map(&p[0], Default::default(), "X").map(|_| ()),
            scene::commonroad::read_scene(&p[1]).map(|_| ()),
            scene::av1::read_map(&p[2]).map(|_| ()),
            scene::av1::read_scenario(&p[3], None).map(|_| ()),
        ]
    });
    if results.is_none() {
        for f in &fifos {
            let _ = std::fs::OpenOptions::new().write(true).open(f);
        }
    }
    for (r, fifo) in results
        .expect("no reader waits on a FIFO")
        .into_iter()
        .zip(&fifos)
    {
        let e = r.expect_err("refused");
        assert_eq!(&e.file, fifo);
        assert!(e.to_string().contains("FIFO"), "{e}");
    }
    // A pedestrian file that is a FIFO, beside a good vehicle file.
    let root = dir.path().join("release");
    let file = release(&root, &rows_with_far_frame(61, 6000));
    let ped = interaction::pedestrian_file(&file);
    assert!(mkfifo(&ped));
    let opts = options(&root);
    let e = within_10_s(move || dataset::read_file(&file, DatasetKind::Interaction, &opts))
        .expect("no hang")
        .expect_err("refused");
    assert_eq!(e.file, ped);
}
