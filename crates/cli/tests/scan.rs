//! `frenetshift scan`: a dataset folder read and checked, its failures and
//! exit codes.

mod support;
use support::{frenetshift, stderr, write};

fn toy_av1_csv(agent: &str) -> String {
    let mut s = String::from("TIMESTAMP,TRACK_ID,OBJECT_TYPE,X,Y,CITY_NAME\n");
    for k in 0..50 {
        let t = 100.0 + 0.1 * k as f64;
        s += &format!("{t},av,AV,{},1,PIT\n{t},a,{agent},{},2,PIT\n", k, 2 * k);
    }
    s
}

#[test]
fn scan_reports_failures_and_exit_codes() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    std::fs::create_dir(d.join("data")).expect("mkdir");
    for k in 0..3 {
        write(&d.join("data"), &format!("{k}.csv"), &toy_av1_csv("AGENT"));
    }
    let o = frenetshift(&["scan", "data", "--json"], d);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert_eq!(v["scenarios_ok"], 3);
    assert_eq!(v["scenarios_failed"], 0);
    assert!(v["scenarios_per_s"].as_f64().expect("number") > 0.0);
    assert_eq!(v["failures"], serde_json::json!([]));

    write(&d.join("data"), "1.csv", &toy_av1_csv("OTHERS"));
    write(&d.join("data"), "2.csv", "TIMESTAMP,TRACK_ID\n");
    let o = frenetshift(&["scan", "data", "--format", "av1", "--json"], d);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert_eq!(v["scenarios_ok"], 1);
    assert_eq!(v["scenarios_failed"], 2);
    let failures = v["failures"].as_array().expect("list");
    assert!(
        failures[0]["file"]
            .as_str()
            .expect("file")
            .ends_with("1.csv")
    );
    assert!(
        failures[0]["error"]
            .as_str()
            .expect("error")
            .contains("exactly one AGENT")
    );
    assert!(
        failures[1]["file"]
            .as_str()
            .expect("file")
            .ends_with("2.csv")
    );
    assert!(
        failures[1]["error"]
            .as_str()
            .expect("error")
            .contains("missing column")
    );

    // Text output names every failure too.
    let o = frenetshift(&["scan", "data"], d);
    assert_eq!(o.status.code(), Some(1));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("2 files failed") && text.contains("1.csv") && text.contains("2.csv"),
        "{text}"
    );

    // Usage errors exit 2.
    assert_eq!(
        frenetshift(&["scan", "no-such-dir"], d).status.code(),
        Some(2)
    );
    assert_eq!(
        frenetshift(&["scan", "data", "--format", "xyz"], d)
            .status
            .code(),
        Some(2)
    );
    // A map folder without this city's map: every scenario fails with "unknown city".
    std::fs::create_dir(d.join("maps")).expect("mkdir");
    let o = frenetshift(&["scan", "data", "--maps", "maps", "--json"], d);
    assert_eq!(o.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert!(
        v["failures"][0]["error"]
            .as_str()
            .expect("e")
            .contains("unknown city 'PIT'"),
        "{v}"
    );
    // A bad map file is a data error listed with the others (exit 1, JSON printed).
    write(
        &d.join("maps"),
        "MIA_1_vector_map.xml",
        "<ArgoverseVectorMap><node id=",
    );
    let o = frenetshift(&["scan", "data", "--maps", "maps", "--json"], d);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let failures = v["failures"].as_array().expect("failures");
    assert!(
        failures.iter().any(|f| f["file"]
            .as_str()
            .is_some_and(|p| p.ends_with("MIA_1_vector_map.xml"))),
        "{v}"
    );
}

#[test]
fn scan_reads_the_real_sample_folders() {
    let shared = common::manifest_dir(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    if !shared.is_dir() {
        eprintln!("SKIP: {} not found", shared.display());
        return;
    }
    for (sub, format, scenarios) in [
        ("argoverse1", "av1", 24),
        ("argoverse2", "av2", 3),
        ("commonroad", "commonroad", 74),
    ] {
        let o = frenetshift(
            &["scan", shared.join(sub).to_str().expect("utf8"), "--json"],
            &shared,
        );
        assert_eq!(o.status.code(), Some(0), "{sub}: {}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
        assert_eq!(v["format"], format);
        assert_eq!(v["scenarios_ok"], scenarios, "{sub}");
    }
}
