//! What holds across the commands: a closed stdout never panics, and results
//! that would be silently wrong are refused.

use std::path::Path;
use std::process::{Command, Output};

mod support;
use support::{frenetshift, stderr, write};

/// Runs the command with its stdout already closed by the reader (as `| head -0`).
fn with_closed_stdout(args: &[&str], dir: &Path) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_frenetshift"))
        .args(args)
        .current_dir(dir)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    drop(child.stdout.take());
    child.wait_with_output().expect("wait")
}

#[test]
fn a_closed_stdout_never_panics() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    write(d, "lane.csv", "x,y\n0,0\n10,0\n20,5\n");
    let points: String = std::iter::once("x,y\n".to_string())
        .chain((0..5000).map(|i| format!("{},{}\n", i % 20, 1)))
        .collect();
    write(d, "points.csv", &points);
    let shared =
        common::manifest_dir(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/argoverse1");
    let mut cases: Vec<Vec<String>> = vec![
        vec!["models".into()],
        vec!["models".into(), "--json".into()],
        vec![
            "frenet".into(),
            "--path".into(),
            "lane.csv".into(),
            "--points".into(),
            "points.csv".into(),
        ],
        vec![
            "synth".into(),
            "--out".into(),
            "syn".into(),
            "--scenarios".into(),
            "30".into(),
        ],
        vec!["motion-stats".into(), "syn".into()],
        vec!["scan".into(), "syn".into()],
        vec![
            "bench".into(),
            "nn".into(),
            "--train".into(),
            "500".into(),
            "--queries".into(),
            "5".into(),
        ],
        vec!["--help".into()],
    ];
    let more: &[&[&str]] = &[
        &[
            "split",
            "--data",
            "syn/data",
            "--out",
            "b",
            "--domains",
            "3",
            "--unseen",
            "2",
        ],
        &["preprocess", "--data", "syn/data", "--out", "cache"],
        &[
            "train",
            "--bench",
            "b",
            "--model",
            "nn",
            "--frame",
            "cartesian",
            "--out",
            "r",
        ],
        &[
            "predict", "--run", "r", "--bench", "b", "--split", "test", "--out", "p",
        ],
        &[
            "experiment",
            "--bench",
            "b",
            "--models",
            "nn",
            "--frames",
            "cartesian",
            "--out",
            "e",
        ],
        &["plot-selection", "syn/data/0.csv", "--out", "sel.png"],
        &["bench", "frenet", "--points", "2000", "--repeats", "1"],
        &["bench", "av1", "--scenarios", "10", "--repeats", "1"],
        &["bench", "split", "--scenarios", "200", "--distinct", "20"],
        &[
            "bench",
            "train",
            "--scenarios",
            "20",
            "--steps",
            "1",
            "--batch",
            "4",
        ],
    ];
    cases.extend(
        more.iter()
            .map(|c| c.iter().map(|a| (*a).to_string()).collect()),
    );
    if shared.is_dir() {
        cases.push(vec![
            "scan".into(),
            shared.display().to_string(),
            "--json".into(),
        ]);
        let av2 = shared.join("../argoverse2").display().to_string();
        cases.push(vec![
            "bench".into(),
            "prep".into(),
            "--data".into(),
            av2,
            "--scenarios".into(),
            "10".into(),
            "--repeats".into(),
            "1".into(),
        ]);
    }
    for args in &cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = with_closed_stdout(&args, d);
        let err = stderr(&o);
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
        assert!(
            matches!(o.status.code(), Some(0..=2)),
            "{args:?}: exit {:?}, {err}",
            o.status.code()
        );
        assert!(
            !err.contains("Broken pipe"),
            "{args:?} complains about the pipe: {err}"
        );
    }
    // A device is not an input file: refused at once, naming it.
    let o = frenetshift(
        &["frenet", "--path", "/dev/zero", "--points", "points.csv"],
        d,
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("/dev/zero") && stderr(&o).contains("not a regular file"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn silent_wrong_results_are_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let run = |args: &[&str]| frenetshift(args, d);
    // A folder with nothing of the asked format: an error saying what was looked for.
    std::fs::create_dir(d.join("empty")).expect("mkdir");
    let o = run(&["scan", "empty", "--format", "av2"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("no av2 data files") && stderr(&o).contains("scenario_*.parquet"),
        "{}",
        stderr(&o)
    );

    assert!(
        run(&["synth", "--out", "syn", "--scenarios", "120", "--seed", "3"])
            .status
            .success()
    );
    // The same synth again is fine (deterministic); another seed over it is refused...
    assert!(
        run(&["synth", "--out", "syn", "--scenarios", "120", "--seed", "3"])
            .status
            .success()
    );
    let o = run(&["synth", "--out", "syn", "--scenarios", "120", "--seed", "4"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("seed: 3 → 4"), "{}", stderr(&o));
    // ... unless asked, and then the folder holds exactly the new data.
    std::fs::write(d.join("syn/notes.txt"), "mine").expect("write");
    let o = run(&[
        "synth",
        "--out",
        "syn",
        "--scenarios",
        "60",
        "--seed",
        "4",
        "--overwrite",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csvs = std::fs::read_dir(d.join("syn/data")).expect("data").count();
    let described: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("syn/synth.json")).expect("synth.json"))
            .expect("json");
    assert_eq!(
        Some(csvs as u64),
        described["scenarios"].as_u64(),
        "{described}"
    );
    assert!(
        d.join("syn/notes.txt").is_file(),
        "only synth's own files are replaced"
    );
    // `bench av1 --dir` never writes over a user's files.
    let before = std::fs::read(d.join("syn/data/0.csv")).expect("0.csv");
    let o = run(&["bench", "av1", "--scenarios", "2", "--dir", "syn/data"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("not empty"), "{}", stderr(&o));
    assert_eq!(
        std::fs::read(d.join("syn/data/0.csv")).expect("0.csv"),
        before
    );

    // Unseen domains covering every domain leave nothing to train on.
    let o = run(&[
        "split",
        "--data",
        "syn/data",
        "--out",
        "b0",
        "--domains",
        "3",
        "--unseen",
        "0,1,2",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("nothing to train on"), "{}", stderr(&o));
    assert!(
        !d.join("b0").exists(),
        "a split that cannot be built leaves no folder"
    );
    // Scenarios without maps have no road features: refused, each file named.
    std::fs::create_dir(d.join("nomap")).expect("mkdir");
    for entry in std::fs::read_dir(d.join("syn/data"))
        .expect("data")
        .take(12)
    {
        let p = entry.expect("entry").path();
        std::fs::copy(&p, d.join("nomap").join(p.file_name().expect("name"))).expect("copy");
    }
    let o = run(&[
        "split",
        "--data",
        "nomap",
        "--out",
        "b1",
        "--domains",
        "2",
        "--unseen",
        "1",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("no lane map"), "{}", stderr(&o));
    assert!(!d.join("b1").exists(), "a failed split leaves no folder");
    // No file loads: said as such (not as an unknown city), each failure once.
    std::fs::create_dir(d.join("allbad")).expect("mkdir");
    std::fs::write(d.join("allbad/0.csv"), "TIMESTAMP,TRACK_ID\n1,2\n").expect("write");
    let o = run(&[
        "split",
        "--data",
        "allbad",
        "--out",
        "b2",
        "--domains-by",
        "city",
        "--unseen",
        "MIA",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("no scenario loaded"), "{}", stderr(&o));
    assert_eq!(
        stderr(&o).matches("allbad/0.csv").count(),
        1,
        "{}",
        stderr(&o)
    );
    assert!(!d.join("b2").exists());
    let o = run(&[
        "split",
        "--data",
        "syn/data",
        "--out",
        "b3",
        "--restarts",
        "0",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    for bad in [
        &["bench", "frenet", "--points", "0"][..],
        &["bench", "frenet", "--repeats", "0"],
        &["bench", "av1", "--scenarios", "0"],
    ] {
        let o = run(bad);
        assert_eq!(o.status.code(), Some(2), "{bad:?}: {}", stderr(&o));
    }

    // A run folder of another frame is not resumed.
    assert!(
        run(&[
            "split",
            "--data",
            "syn/data",
            "--out",
            "bench",
            "--domains",
            "3",
            "--unseen",
            "2"
        ])
        .status
        .success()
    );
    assert!(
        run(&[
            "train",
            "--bench",
            "bench",
            "--model",
            "nn",
            "--frame",
            "cartesian",
            "--out",
            "r"
        ])
        .status
        .success()
    );
    let o = run(&[
        "train", "--bench", "bench", "--model", "nn", "--frame", "frenet", "--out", "r",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains(r#"normalizer.frame: "cartesian" → "frenet""#),
        "{}",
        stderr(&o)
    );
    let o = run(&[
        "train",
        "--bench",
        "bench",
        "--model",
        "nn",
        "--frame",
        "frenet",
        "--out",
        "r",
        "--overwrite",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // A figure must be a PNG.
    let o = run(&["plot-selection", "syn/data/0.csv", "--out", "sel.jpg"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains(".png"), "{}", stderr(&o));
    // A missing folder is said plainly, not as the encoder's debug dump.
    let o = run(&["plot-selection", "syn/data/0.csv", "--out", "nodir/sel.png"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("the folder nodir does not exist") && !stderr(&o).contains("Os {"),
        "{}",
        stderr(&o)
    );
}
