//! `frenetshift preprocess` and its resumable cache, and `plot-selection`.

mod support;
use support::{frenetshift, stderr, write};

#[test]
fn preprocess_resumes_and_plot_selection_writes_a_png() {
    let av2 =
        common::manifest_dir(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/argoverse2");
    if !av2.is_dir() {
        eprintln!("SKIP: {} not found", av2.display());
        return;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let data = av2.to_str().expect("utf8");
    let o = frenetshift(&["preprocess", "--data", data, "--out", "cache"], d);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        out.contains("3 samples written, 0 files already done, 0 failures"),
        "{out}"
    );
    assert!(!out.contains("no usable lane"), "{out}");
    // Argoverse 1 without its city maps: every sample falls back to a straight
    // reference path, and preprocess says so.
    let av1 = av2.with_file_name("argoverse1");
    let o = frenetshift(
        &[
            "preprocess",
            "--data",
            av1.to_str().expect("utf8"),
            "--out",
            "av1",
        ],
        d,
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let written = String::from_utf8_lossy(&o.stdout).into_owned();
    let n = written
        .split(" samples written")
        .next()
        .and_then(|h| h.rsplit(' ').next())
        .and_then(|n| n.parse::<usize>().ok())
        .expect("a count");
    assert!(n > 0, "{written}");
    assert!(
        written.contains(&format!("{n} of the samples written have no usable lane")),
        "{written}"
    );
    let o = frenetshift(&["preprocess", "--data", data, "--out", "cache"], d);
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        out.contains("0 samples written, 3 files already done"),
        "{out}"
    );
    let frenet_dirs: Vec<_> = std::fs::read_dir(d.join("cache")).expect("cache").collect();
    assert_eq!(frenet_dirs.len(), 1);
    let o = frenetshift(
        &[
            "preprocess",
            "--data",
            data,
            "--out",
            "cache",
            "--frame",
            "cartesian",
        ],
        d,
    );
    assert_eq!(o.status.code(), Some(0));
    assert_eq!(
        std::fs::read_dir(d.join("cache")).expect("cache").count(),
        2,
        "one folder per config"
    );

    let scenario = av2
        .join("0a0a2bb7-c4f4-44cd-958a-9ee15cb34aca")
        .join("scenario_0a0a2bb7-c4f4-44cd-958a-9ee15cb34aca.parquet");
    let o = frenetshift(
        &[
            "plot-selection",
            scenario.to_str().expect("utf8"),
            "--out",
            "fig.png",
            "--size",
            "400x300",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let png = std::fs::read(d.join("fig.png")).expect("png");
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    // Width and height from the IHDR chunk.
    assert_eq!(
        u32::from_be_bytes([png[16], png[17], png[18], png[19]]),
        400
    );
    assert_eq!(
        u32::from_be_bytes([png[20], png[21], png[22], png[23]]),
        300
    );
    let o = frenetshift(&["plot-selection", "nothing.txt", "--out", "x.png"], d);
    assert!(!o.status.success());
}

/// The preprocess cache resumes only files that did not change since, read
/// with the same windows: a rewritten dataset or another `--window` is
/// recomputed, not served stale.
#[test]
fn preprocess_recomputes_changed_files_and_other_windows() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let run = |args: &[&str]| {
        let o = frenetshift(args, d);
        assert_eq!(o.status.code(), Some(0), "{args:?}: {}", stderr(&o));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let synth = |seed: &str| {
        run(&[
            "synth",
            "--out",
            "syn",
            "--scenarios",
            "5",
            "--seed",
            seed,
            "--overwrite",
        ])
    };
    let prep = |extra: &[&str]| {
        let mut args = vec!["preprocess", "--data", "syn", "--out", "cache"];
        args.extend_from_slice(extra);
        run(&args)
    };
    synth("1");
    assert!(prep(&[]).contains("5 samples written, 0 files already done"));
    assert!(prep(&[]).contains("0 samples written, 5 files already done"));
    synth("2");
    let out = prep(&[]);
    assert!(
        out.contains("5 samples written, 0 files already done"),
        "{out}"
    );
    // Windows do not change Argoverse samples: still done.
    let out = prep(&["--window", "1+3"]);
    assert!(
        out.contains("0 samples written, 5 files already done"),
        "{out}"
    );
    // For CommonRoad another window is another set of samples, kept beside
    // the first: both resume.
    let cr =
        common::manifest_dir(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/commonroad");
    if cr.is_dir() {
        let cr = cr.to_str().expect("utf8");
        let prep_cr = |extra: &[&str]| {
            let mut args = vec!["preprocess", "--data", cr, "--out", "crcache"];
            args.extend_from_slice(extra);
            let o = frenetshift(&args, d);
            String::from_utf8_lossy(&o.stdout).into_owned()
        };
        let first = prep_cr(&[]);
        assert!(first.contains(" 0 files already done"), "{first}");
        let other = prep_cr(&["--window", "1+3"]);
        assert!(other.contains(" 0 files already done"), "{other}");
        assert_ne!(
            first.split(" samples").next(),
            other.split(" samples").next(),
            "other windows, other counts: {first} / {other}"
        );
        for extra in [&[][..], &["--window", "1+3"]] {
            let again = prep_cr(extra);
            assert!(again.contains("0 samples written"), "{extra:?}: {again}");
        }
    }
    // A bad normalizer config is one error before anything is read or made,
    // and a config naming another frame than --frame is refused.
    for (config, says) in [
        (r#"{"top_k": 0}"#, "top_k"),
        (r#"{"frame": "cartesian"}"#, "--frame is frenet"),
    ] {
        write(d, "n.json", config);
        let o = frenetshift(
            &[
                "preprocess",
                "--data",
                "syn",
                "--config",
                "n.json",
                "--out",
                "bad",
            ],
            d,
        );
        assert_eq!(o.status.code(), Some(2), "{config}: {}", stderr(&o));
        assert!(stderr(&o).contains(says), "{config}: {}", stderr(&o));
        assert_eq!(stderr(&o).matches("n.json").count(), 1, "{}", stderr(&o));
        assert!(!d.join("bad").exists(), "{config}: nothing made");
    }
}
