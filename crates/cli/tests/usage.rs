//! Usage errors exit with status 2 and say what is wrong; what the input
//! carries is printed with its control characters escaped.

use std::process::Output;

mod support;
use support::{frenetshift, stderr};

fn assert_usage(o: &Output, needle: &str) {
    assert_eq!(o.status.code(), Some(2), "{}", stderr(o));
    assert!(stderr(o).contains(needle), "{}", stderr(o));
}

#[test]
fn bad_arguments_are_usage_errors_with_status_2() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    std::fs::create_dir(d.join("data")).expect("mkdir");
    let o = frenetshift(
        &[
            "plot-selection",
            "x.csv",
            "--out",
            "f.png",
            "--size",
            "10x10",
        ],
        d,
    );
    assert_usage(&o, "--size 10x10");
    let o = frenetshift(&["plot-selection", "x.csv", "--out", "f.jpg"], d);
    assert_usage(&o, "name it *.png");
    let o = frenetshift(
        &["split", "--data", "data", "--out", "b", "--domains", "0"],
        d,
    );
    assert_usage(&o, "--domains must be at least 1");
    let o = frenetshift(
        &["split", "--data", "data", "--out", "b", "--domains", "1"],
        d,
    );
    assert_usage(&o, "--unseen 7: not below --domains 1");
    let o = frenetshift(&["scan", "data", "--format", "av1", "--maps", "nowhere"], d);
    assert_usage(&o, "--maps nowhere: not a folder");
}

#[test]
fn a_negative_origin_needs_no_equals_sign() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    std::fs::create_dir(d.join("data")).expect("mkdir");
    let o = frenetshift(
        &[
            "scan",
            "data",
            "--format",
            "interaction",
            "--origin",
            "-33.9,151.2",
        ],
        d,
    );
    assert!(
        !stderr(&o).contains("unexpected argument") && !stderr(&o).contains("a value is required"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn control_characters_from_input_are_escaped_when_printed() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let o = frenetshift(
        &[
            "plot-selection",
            "x.csv",
            "--out",
            "f.png",
            "--size",
            "\u{1b}[2J",
        ],
        d,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(!err.contains('\u{1b}'), "raw escape printed: {err:?}");
    assert!(err.contains("\\u{1b}[2J"), "{err}");
}
