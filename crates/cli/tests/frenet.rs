//! `frenetshift frenet`: city ↔ Frenét through CSV files, and its errors
//! naming the file and the line.

mod support;
use support::{frenetshift, stderr, write};

#[test]
fn frenet_command_round_trips_through_csv() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    write(d, "path.csv", "x,y\n0,0\n0,10\n0,20\n10,20\n");
    write(d, "points.csv", "y,x\n5,-1\n22,-3\n-2,0.5\n25,12\n");
    let o = frenetshift(
        &[
            "frenet",
            "--path",
            "path.csv",
            "--points",
            "points.csv",
            "--out",
            "sd.csv",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let sd = std::fs::read_to_string(d.join("sd.csv")).expect("output");
    let lines: Vec<&str> = sd.lines().collect();
    assert_eq!(lines.len(), 5, "{sd}");
    assert_eq!(lines[0], "s,d,status");
    assert_eq!(lines[1], "5,1,interior");
    assert!(lines[3].ends_with(",before_start"), "{sd}");
    assert!(lines[4].ends_with(",after_end"), "{sd}");

    // Back to x,y with --inverse, printed to stdout.
    let o = frenetshift(
        &[
            "frenet",
            "--path",
            "path.csv",
            "--points",
            "sd.csv",
            "--inverse",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let xy = String::from_utf8(o.stdout).expect("utf8");
    let rows: Vec<(f64, f64)> = xy
        .lines()
        .skip(1)
        .map(|l| {
            let (x, y) = l.split_once(',').expect("two columns");
            (x.parse().expect("x"), y.parse().expect("y"))
        })
        .collect();
    let expected = [(-1.0, 5.0), (-3.0, 22.0), (0.5, -2.0), (12.0, 25.0)];
    assert_eq!(rows.len(), expected.len());
    for (got, want) in rows.iter().zip(expected) {
        assert!(
            (got.0 - want.0).abs() < 1e-12 && (got.1 - want.1).abs() < 1e-12,
            "{got:?} vs {want:?}"
        );
    }
}

#[test]
fn malformed_csv_names_file_and_line() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    write(d, "path.csv", "x,y\n0,0\n10,0\n");
    write(d, "bad_value.csv", "x,y\n1,2\n3,abc\n");
    write(d, "no_column.csv", "x,z\n1,2\n");
    write(d, "nan.csv", "x,y\n1,NaN\n");
    write(d, "short_path.csv", "x,y\n1,1\n1,1\n");

    let cases = [
        (
            vec!["--points", "bad_value.csv"],
            "bad_value.csv line 3: column 'y': 'abc'",
        ),
        (
            vec!["--points", "no_column.csv"],
            "no_column.csv line 1: missing column 'y'",
        ),
        (
            vec!["--points", "nan.csv"],
            "nan.csv line 2: column 'y': 'NaN' is not a finite number",
        ),
        (vec!["--points", "missing.csv"], "cannot open missing.csv"),
    ];
    for (extra, message) in cases {
        let mut args = vec!["frenet", "--path", "path.csv"];
        args.extend(extra);
        let o = frenetshift(&args, d);
        assert!(!o.status.success());
        assert!(
            stderr(&o).contains(message),
            "expected '{message}' in: {}",
            stderr(&o)
        );
    }
    let o = frenetshift(
        &["frenet", "--path", "short_path.csv", "--points", "nan.csv"],
        d,
    );
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains("short_path.csv") && err.contains("at least 2 distinct points"),
        "{err}"
    );
    // Nothing is written when the command fails.
    let o = frenetshift(
        &[
            "frenet",
            "--path",
            "path.csv",
            "--points",
            "bad_value.csv",
            "--out",
            "o.csv",
        ],
        d,
    );
    assert!(!o.status.success());
    assert!(!d.join("o.csv").exists());
}
