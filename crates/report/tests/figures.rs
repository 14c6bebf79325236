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
