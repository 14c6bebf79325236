//! Motion statistics of focal tracks, to compare generated traffic with real
//! data: speed, |acceleration| and |heading change rate| from differences over a
//! baseline of [`BASELINE_STEPS`] steps (0.5 s at 10 Hz) using the scenario's
//! real timestamps. One-step differences would measure tracking noise, not
//! motion (real Argoverse 1 tracks give a median one-step |acceleration| of
//! about 14 m/s²).

use scene::Scenario;

/// Steps between the two positions of a difference.
pub const BASELINE_STEPS: usize = 5;

/// Median and 95th percentile of one quantity.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Summary {
    /// Median.
    pub median: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Number of values.
    pub count: usize,
}

/// Motion statistics of a set of scenarios' focal tracks.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct MotionStats {
    /// Speed, m/s.
    pub speed_mps: Summary,
    /// |Acceleration|, m/s².
    pub accel_mps2: Summary,
    /// |Heading change rate| between displacements longer than 1 m, deg/s.
    pub heading_rate_dps: Summary,
}

fn summary(mut v: Vec<f64>) -> Summary {
    v.retain(|x| x.is_finite());
    v.sort_by(f64::total_cmp);
    let q = |p: f64| {
        if v.is_empty() {
            0.0
        } else {
            v[((v.len() - 1) as f64 * p).round() as usize]
        }
    };
    Summary {
        median: q(0.5),
        p95: q(0.95),
        count: v.len(),
    }
}

/// Statistics over the focal tracks of `scenarios` (all steps present).
pub fn motion_stats<'a>(scenarios: impl IntoIterator<Item = &'a Scenario>) -> MotionStats {
    let (mut speeds, mut accels, mut rates) = (Vec::new(), Vec::new(), Vec::new());
    for s in scenarios {
        let f = s.focal_track();
        let pts: Vec<(f64, frenet::Point2)> = s
            .timestamps_s
            .iter()
            .zip(&f.states)
            .filter_map(|(&t, st)| st.map(|st| (t, st.position)))
            .collect();
        let k = BASELINE_STEPS;
        // (mid time, speed, heading if the displacement is long enough) per baseline.
        let spans: Vec<(f64, f64, Option<f64>)> = pts
            .windows(k + 1)
            .filter_map(|w| {
                let (a, b) = (w[0], w[k]);
                let dt = b.0 - a.0;
                (dt > 0.0).then(|| {
                    let (dx, dy) = (b.1.x - a.1.x, b.1.y - a.1.y);
                    let d = dx.hypot(dy);
                    (0.5 * (a.0 + b.0), d / dt, (d > 1.0).then(|| dy.atan2(dx)))
                })
            })
            .collect();
        for (i, &(t, v, h)) in spans.iter().enumerate() {
            speeds.push(v);
            if let Some(&(t2, v2, h2)) = spans.get(i + k) {
                let dt = t2 - t;
                if dt > 0.0 {
                    accels.push(((v2 - v) / dt).abs());
                    if let (Some(h), Some(h2)) = (h, h2) {
                        rates.push(
                            ((h2 - h).sin().atan2((h2 - h).cos()) / dt)
                                .abs()
                                .to_degrees(),
                        );
                    }
                }
            }
        }
    }
    MotionStats {
        speed_mps: summary(speeds),
        accel_mps2: summary(accels),
        heading_rate_dps: summary(rates),
    }
}
