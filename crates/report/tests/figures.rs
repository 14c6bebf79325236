//! Figures on hand-made inputs: a PNG of the expected size, and the legend the
//! function reports drawing is the one it was given.

use frenet::Point2;

fn line(y: f64, n: usize) -> Vec<Point2> {
    (0..n).map(|i| Point2::new(i as f64, y)).collect()
}

#[test]
fn fig5_has_its_legend_and_size() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("fig5.png");
    let a = vec![line(1.0, 30), line(2.0, 30)];
    let b = vec![line(0.5, 30)];
    let legend = report::plot_predictions(
        None,
        &line(0.0, 20),
        &line(0.0, 30),
        [
            report::Variant {
                name: "Cartesian: 2 modes, minFDE 1.00 m",
                modes: &a,
                probabilities: Some(&[0.7, 0.3]),
            },
            report::Variant {
                name: "Frenét+: 1 mode, minFDE 0.50 m",
                modes: &b,
                probabilities: None,
            },
        ],
        "hand-made",
        &out,
    )
    .expect("draw");
    assert_eq!(
        legend,
        vec![
            "lanes",
            "observed history",
            "ground truth",
            "Cartesian: 2 modes, minFDE 1.00 m",
            "Frenét+: 1 mode, minFDE 0.50 m"
        ]
    );
    let bytes = std::fs::read(&out).expect("png");
    assert_eq!(&bytes[1..4], b"PNG");
    // IHDR: width and height, big-endian, at bytes 16..24.
    let w = u32::from_be_bytes([bytes[16], bytes[17], bytes[18], bytes[19]]);
    let h = u32::from_be_bytes([bytes[20], bytes[21], bytes[22], bytes[23]]);
    assert_eq!((w, h), (1000, 1060));
    // A figure must be a PNG.
    let bad = report::plot_predictions(
        None,
        &line(0.0, 20),
        &line(0.0, 30),
        [
            report::Variant {
                name: "a",
                modes: &a,
                probabilities: None,
            },
            report::Variant {
                name: "b",
                modes: &b,
                probabilities: None,
            },
        ],
        "hand-made",
        &dir.path().join("fig5.jpg"),
    );
    assert!(bad.is_err());
}

#[test]
fn the_domain_scatter_is_drawn() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("domains.png");
    let points: Vec<([f64; 2], usize)> = (0..300)
        .map(|i| {
            (
                [
                    (i % 3) as f64 * 5.0 + (i as f64 * 0.01),
                    (i % 7) as f64 * 0.1,
                ],
                i % 3,
            )
        })
        .collect();
    let centers = [[0.0, 0.3], [5.0, 0.3], [10.0, 0.3]];
    let labels = report::DomainLabels {
        explained: [0.6, 0.2],
        unseen: &[2],
        names: &[],
    };
    report::plot_domains(&points, &centers, &labels, &out, 1_000).expect("draw");
    let bytes = std::fs::read(&out).expect("png");
    let w = u32::from_be_bytes([bytes[16], bytes[17], bytes[18], bytes[19]]);
    assert_eq!(w, 1000);
    assert!(
        bytes.len() > 10_000,
        "a real picture: {} bytes",
        bytes.len()
    );
}

fn png_size(path: &std::path::Path) -> (u32, u32) {
    let bytes = std::fs::read(path).expect("png");
    assert_eq!(&bytes[1..4], b"PNG", "{} is a PNG", path.display());
    let w = u32::from_be_bytes([bytes[16], bytes[17], bytes[18], bytes[19]]);
    let h = u32::from_be_bytes([bytes[20], bytes[21], bytes[22], bytes[23]]);
    (w, h)
}

fn summary(min_fde: f64) -> eval::Summary {
    eval::Summary {
        min_ade: min_fde / 2.0,
        min_fde,
        mr: 0.25,
        brier_min_fde: None,
        count: 10,
        brier_count: 0,
    }
}

/// Two models × two frames over domains 0, 1 (seen) and 2 (unseen).
fn rows() -> Vec<eval::TableRow> {
    let mut rows = Vec::new();
    for (m, model) in ["nn", "lstm-ed"].iter().enumerate() {
        for (f, frame) in ["cartesian", "frenet"].iter().enumerate() {
            let base = 1.0 + m as f64 + 0.5 * f as f64;
            rows.push(eval::TableRow {
                model: (*model).into(),
                frame: (*frame).into(),
                k: 6,
                seen: summary(base),
                seen_select: Some(summary(base * 0.9)),
                unseen: summary(base * 1.5),
                seen_k1: summary(base * 2.0),
                unseen_k1: summary(base * 3.0),
                per_domain: [
                    (0, summary(base)),
                    (1, summary(base * 1.1)),
                    (2, summary(base * 1.5)),
                ]
                .into_iter()
                .collect(),
                modes_produced: [(6, 10)].into_iter().collect(),
                // The Frenét rows have a shift gap, the Cartesian ones none.
                unseen_b: (f == 1).then(|| summary(base * 1.4)),
                oracle_b: (f == 1).then(|| summary(base * 1.2)),
                shift_gap_pct: (f == 1)
                    .then(|| eval::shift_gap_percent(&summary(base * 1.4), &summary(base * 1.2))),
                // minADE's interval excludes zero, minFDE's does not.
                shift_gap_ci: (f == 1).then(|| {
                    let ci = |lo_pct: f64, hi_pct: f64| eval::GapCi {
                        gap_pct: 100.0 * (1.4 / 1.2 - 1.0),
                        lo_pct,
                        hi_pct,
                        count: 10,
                    };
                    eval::ShiftGapCi {
                        min_ade: ci(10.0, 20.0),
                        min_fde: ci(-2.0, 30.0),
                    }
                }),
                diff_ci: (f == 1).then(|| {
                    let ci =
                        eval::bootstrap_mean_ci(&[-0.1, -0.3, 0.1, -0.2], 200, 1).expect("pairs");
                    eval::FrameDiff {
                        against: "cartesian".into(),
                        min_ade: ci,
                        min_fde: ci,
                    }
                }),
                seeds: Vec::new(),
                std: None,
            });
        }
    }
    rows
}

#[test]
fn the_domain_bars_name_each_frame_once() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("bars.png");
    let legend = report::plot_domain_bars(&rows(), &[2], &out).expect("draw");
    assert_eq!(legend, vec!["Cartesian", "Frenét+"]);
    // 100 px of title and key, 330 px per model.
    assert_eq!(png_size(&out), (1200, 100 + 2 * 330));
    assert!(report::plot_domain_bars(&[], &[2], &dir.path().join("none.png")).is_err());
}

#[test]
fn the_overlap_grid_labels_rows_and_marks_unseen() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("overlap.png");
    let points: Vec<([f64; 2], usize)> = (0..90)
        .map(|i| ([(i % 3) as f64 + 0.01 * i as f64, (i % 5) as f64], i % 3))
        .collect();
    let labels = report::DomainLabels {
        explained: [0.5, 0.3],
        unseen: &[1],
        names: &[],
    };
    let names = report::plot_overlap(&points, 3, &labels, &out, 100).expect("draw");
    assert_eq!(names, vec!["0", "1*", "2"]);
    assert_eq!(png_size(&out), (1500, 1560));
}

#[test]
fn fig6_has_its_colour_bars_and_is_symmetric_on_a_straight() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("fig6.png");
    let straight = frenet::ReferencePath::new(&line(0.0, 40)).expect("path");
    // On a straight line the Frenét and Cartesian errors agree.
    let max = report::plot_error_contours(&straight, 20.0, 5.0, &out).expect("draw");
    assert!(max < 1e-9, "straight: {max}");
    assert_eq!(png_size(&out), (1500, 640));
}

#[test]
fn the_report_page_holds_table_two_and_only_its_links() {
    let rows = rows();
    let figures = [report::html::Figure {
        path: "figures/a b&c.png".into(),
        caption: "a <caption>".into(),
        wide: true,
    }];
    let run = [("command".to_string(), "frenetshift demo".to_string())];
    let files = [("table2.csv".to_string(), "Table II".to_string())];
    let html = report::html::index_html(&report::html::Page {
        title: "t",
        run: &run,
        manifest: None,
        rows: &rows,
        figures: &figures,
        files: &files,
        sections: &[report::html::Section {
            title: "Diagnostics <1>".into(),
            header: vec!["group".into(), "share".into()],
            rows: vec![vec!["unseen".into(), "64.8%".into()]],
            note: "a note".into(),
            text_columns: 1,
        }],
    });
    assert!(html.contains("<h2>Diagnostics &lt;1&gt;</h2>"));
    assert!(html.contains("<td class=\"l\">unseen</td><td class=\"r\">64.8%</td>"));
    for r in &rows {
        for v in [
            r.seen.min_ade,
            r.seen.min_fde,
            r.unseen.min_ade,
            r.unseen.min_fde,
        ] {
            assert!(html.contains(&format!("{v:.3}")), "{v:.3} in the page");
        }
    }
    assert!(html.contains("(+50.0%)"), "the seen → unseen change");
    // The shift gap: 1.4 / 1.2 − 1 on the Frenét rows only.
    assert!(
        html.contains("Shift gap") && html.contains("+16.7%"),
        "the shift gap"
    );
    let md = report::tables::table2_document(&rows);
    assert_eq!(md.matches("+16.7%").count(), 4 + 4, "{md}");
    assert!(
        md.contains("| nn | frenet | cartesian | 4 | -0.125 ["),
        "{md}"
    );
    assert!(html.contains("Frenét+ against the original frame"));
    let csv = report::tables::table2_csv(&rows);
    // The gap's columns, then its intervals (lo, hi for minADE and minFDE).
    let line: Vec<&str> = csv
        .lines()
        .nth(2)
        .expect("a Frenét row")
        .split(',')
        .collect();
    assert_eq!(line.len(), 25, "{csv}");
    assert_eq!(line[18..21], ["16.67", "16.67", "0.00"], "{csv}");
    assert_eq!(line[21..25], ["10.00", "20.00", "-2.00", "30.00"], "{csv}");
    assert!(
        md.contains("| +16.7% [+10.0, +20.0] |") && md.contains("| +16.7% [-2.0, +30.0] |"),
        "each metric's own interval: {md}"
    );
    // Coloured only when the interval excludes zero.
    assert!(
        html.contains(
            "<span class=\"worse\">+16.7%</span><br><span class=\"ci\">[+10.0, +20.0]</span>"
        ),
        "minADE's gap, coloured"
    );
    assert!(
        html.contains("<span>+16.7%</span><br><span class=\"ci\">[-2.0, +30.0]</span>"),
        "minFDE's gap, plain"
    );
    assert!(
        html.contains("(2,000 resamples)"),
        "the resamples, formatted"
    );
    assert!(html.contains("a &lt;caption&gt;"), "captions are escaped");
    assert!(!html.contains("<script"), "no script");
    assert_eq!(
        report::html::links(&html),
        vec!["figures/a b&c.png", "figures/a b&c.png", "table2.csv"]
    );
}

/// A fork: one lane that leads into a straight lane and a left turn, and a
/// focal agent driving straight along it.
fn fork_scenario() -> scene::Scenario {
    use scene::{DatasetKind, LaneMap, ObjectType, RawLane, Track, TrackCategory, TrackState};
    let lane = |id: i64, pts: Vec<Point2>, succ: &[i64], pred: &[i64]| RawLane {
        successors: succ.to_vec(),
        predecessors: pred.to_vec(),
        ..RawLane::new(id, pts)
    };
    let straight = |x0: f64, x1: f64| -> Vec<Point2> {
        (0..=30)
            .map(|k| Point2::new(x0 + (x1 - x0) * f64::from(k) / 30.0, 0.0))
            .collect()
    };
    let turn: Vec<Point2> = (0..=30)
        .map(|k| {
            let a = (-90.0 + 90.0 * f64::from(k) / 30.0_f64).to_radians();
            Point2::new(20.0 * a.cos(), 20.0 + 20.0 * a.sin())
        })
        .collect();
    let map = LaneMap::new(
        "TEST",
        vec![
            lane(1, straight(-60.0, 0.0), &[2, 3], &[]),
            lane(2, straight(0.0, 60.0), &[], &[1]),
            lane(3, turn, &[], &[1]),
        ],
    )
    .expect("map");
    let states = (0..50)
        .map(|k| {
            Some(TrackState {
                position: Point2::new(-40.0 + f64::from(k), 0.2),
                heading_rad: None,
                velocity_mps: None,
            })
        })
        .collect();
    scene::Scenario {
        id: "fork".into(),
        dataset: DatasetKind::Av1,
        city: "TEST".into(),
        source_file: "fork.csv".into(),
        timestamps_s: (0..50).map(|k| f64::from(k) * 0.1).collect(),
        step_hz: 10.0,
        obs_steps: 20,
        pred_steps: 30,
        tracks: vec![Track {
            id: "agent".into(),
            object_type: ObjectType::Vehicle,
            category: TrackCategory::Focal,
            states,
        }],
        focal: 0,
        map: Some(std::sync::Arc::new(map)),
    }
}

#[test]
fn the_selection_figure_lists_every_candidate_by_score() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("sel.png");
    let fig = report::plot_selection(
        &fork_scenario(),
        &prep::NormalizerConfig::default(),
        &out,
        (900, 800),
    )
    .expect("draw");
    assert!(fig.candidates >= 2, "the fork has two ways: {fig:?}");
    assert_eq!(
        fig.labels.len(),
        fig.candidates.min(report::SELECTION_LISTED)
    );
    assert!(fig.labels[0].starts_with("#1  S1 ") && fig.labels[0].ends_with("chosen"));
    assert!(fig.labels[1].starts_with("#2  S1 ") && !fig.labels[1].contains("chosen"));
    assert_eq!(png_size(&out), (900, 800));
}

#[test]
fn the_selection_figure_chooses_the_path_the_normalizer_uses() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scenario = fork_scenario();
    let config = prep::NormalizerConfig::default();
    let fig = report::plot_selection(&scenario, &config, &dir.path().join("sel.png"), (600, 600))
        .expect("draw");
    let sample = prep::normalize(&scenario, &config).expect("normalize");
    let prep::SampleTransform::Frenet { paths, scores, .. } = &sample.transform else {
        panic!("a Frenét sample: {:?}", sample.transform);
    };
    let selection = prep::select_reference(
        &scenario,
        &sample_observed(&scenario),
        prep::Ranking::S1S2,
        &config.candidates,
    );
    let (chosen, best) = selection.best().expect("a candidate");
    assert_eq!((fig.selected, fig.score), (best.index, best.score));
    assert_eq!(fig.score, scores[0]);
    let vertices: Vec<[f64; 2]> = chosen.path.vertices().iter().map(|p| [p.x, p.y]).collect();
    assert_eq!(
        paths[0], vertices,
        "the figure's chosen path is the sample's"
    );
}

fn sample_observed(scenario: &scene::Scenario) -> Vec<Point2> {
    let focal = scenario.focal_track();
    (0..scenario.obs_steps)
        .map(|t| focal.position(t).expect("observed"))
        .collect()
}
