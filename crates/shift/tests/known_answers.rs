//! PCA and K-Means against answers computed by hand.

use shift::{kmeans, pca};

/// Points on a rotated ellipse: semi-axes 3 (along 30°) and 1 (along 120°),
/// sampled at 360 evenly spaced angles, centred at the origin.
fn ellipse() -> Vec<Vec<f64>> {
    let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    (0..360)
        .map(|k| {
            let t = f64::from(k).to_radians();
            let (u, v) = (3.0 * t.cos(), t.sin());
            vec![c * u - s * v, s * u + c * v]
        })
        .collect()
}

#[test]
fn pca_finds_the_known_axes_and_variances() {
    let p = pca::Pca::fit(&ellipse(), 2);
    // Variance of a·cos(t) over a full period is a²/2: 4.5 and 0.5.
    assert!(
        (p.explained_variance[0] - 4.5).abs() < 1e-9,
        "{:?}",
        p.explained_variance
    );
    assert!(
        (p.explained_variance[1] - 0.5).abs() < 1e-9,
        "{:?}",
        p.explained_variance
    );
    assert!((p.explained_ratio[0] - 0.9).abs() < 1e-9);
    let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    // Signs are fixed: the largest entry of each component is positive.
    let first = &p.components[0];
    assert!(
        (first[0] - c).abs() < 1e-9 && (first[1] - s).abs() < 1e-9,
        "{first:?}"
    );
    let second = &p.components[1];
    // (−sin 30°, cos 30°) has its largest entry (cos 30°) positive already.
    assert!(
        (second[0] + s).abs() < 1e-9 && (second[1] - c).abs() < 1e-9,
        "{second:?}"
    );
    // Projection of a point on the major axis.
    let q = p.project(&[3.0 * c, 3.0 * s]);
    assert!((q[0] - 3.0).abs() < 1e-9 && q[1].abs() < 1e-9, "{q:?}");
}

#[test]
fn standardizer_gives_zero_mean_unit_deviation() {
    let rows = vec![vec![1.0, 10.0, 5.0], vec![3.0, 30.0, 5.0]];
    let z = pca::Standardizer::fit(&rows);
    assert_eq!(z.mean, vec![2.0, 20.0, 5.0]);
    assert_eq!(
        z.apply(&[3.0, 30.0, 5.0]),
        vec![1.0, 1.0, 0.0],
        "zero deviation → 1"
    );
}

#[test]
fn kmeans_recovers_separated_clusters_with_known_inertia() {
    // Three clusters of four points each: the corners of a 2 × 2 square around
    // (0, 0), (100, 0) and (0, 100). Each point is √2 from its centre: inertia
    // 12 · 2 = 24.
    let centres = [[0.0, 0.0], [100.0, 0.0], [0.0, 100.0]];
    let mut points = Vec::new();
    for c in centres {
        for (dx, dy) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
            points.push(vec![c[0] + dx, c[1] + dy]);
        }
    }
    let km = kmeans::fit(&points, 3, 5, 7);
    assert!((km.inertia - 24.0).abs() < 1e-9, "inertia {}", km.inertia);
    let mut found: Vec<[i64; 2]> = km
        .centers
        .iter()
        .map(|c| [c[0].round() as i64, c[1].round() as i64])
        .collect();
    found.sort_unstable();
    assert_eq!(found, vec![[0, 0], [0, 100], [100, 0]]);
    for (i, p) in points.iter().enumerate() {
        let same = kmeans::nearest(&km.centers, p);
        let first_of_its_cluster = &points[i / 4 * 4];
        assert_eq!(
            same,
            kmeans::nearest(&km.centers, first_of_its_cluster),
            "point {i}"
        );
    }
}
