//! Motion statistics of tracks, to compare generated traffic with real data:
//! speed, |acceleration| and |heading change rate| from differences over a
//! baseline of `k` frames, using the recorded timestamps.
//!
//! At a baseline of 1 frame (0.1 s at 10 Hz) the figures are dominated by
//! tracking noise (real Argoverse 1 focal tracks: median |acceleration| of
//! about 14 m/s²); at 10 frames (1 s) mostly by motion. [`HORIZONS`] gives the
//! three baselines the realism fit matches at once.

use frenet::Point2;
use scene::Scenario;

/// Steps between the two positions of a difference, by default (0.5 s at 10 Hz).
pub const BASELINE_STEPS: usize = 5;
/// Baselines compared by `motion-stats` and the realism fit, in frames (0.1, 0.5, 1 s).
pub const HORIZONS: [usize; 3] = [1, 5, 10];
/// Heading rates are measured only where the speed over the baseline is above this, m/s.
pub const MIN_HEADING_SPEED_MPS: f64 = 2.0;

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

/// Motion statistics of a set of tracks at one baseline.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct MotionStats {
    /// Baseline, frames.
    pub baseline_steps: usize,
    /// Speed, m/s.
    pub speed_mps: Summary,
    /// |Acceleration|, m/s².
    pub accel_mps2: Summary,
    /// |Heading change rate| where the speed is above [`MIN_HEADING_SPEED_MPS`], deg/s.
    pub heading_rate_dps: Summary,
}

/// Median and 95th percentile of `v` (non-finite values dropped; sorts in place).
pub fn summary(mut v: Vec<f64>) -> Summary {
    v.retain(|x| x.is_finite());
    v.sort_unstable_by(f64::total_cmp);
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

/// Raw values of speed, |acceleration| and |heading rate| gathered over tracks.
#[derive(Clone, Debug, Default)]
pub struct MotionValues {
    speeds: Vec<f64>,
    accels: Vec<f64>,
    rates: Vec<f64>,
}

impl MotionValues {
    /// Adds one track: consecutive recorded (time s, position) pairs, baseline `k` frames.
    pub fn add_track(&mut self, pts: &[(f64, Point2)], k: usize) {
        let k = k.max(1);
        // (mid time, speed, heading if fast enough) per baseline.
        let spans: Vec<(f64, f64, Option<f64>)> = pts
            .windows(k + 1)
            .filter_map(|w| {
                let (a, b) = (w[0], w[k]);
                let dt = b.0 - a.0;
                (dt > 0.0).then(|| {
                    let (dx, dy) = (b.1.x - a.1.x, b.1.y - a.1.y);
                    let v = dx.hypot(dy) / dt;
                    (
                        0.5 * (a.0 + b.0),
                        v,
                        (v > MIN_HEADING_SPEED_MPS).then(|| dy.atan2(dx)),
                    )
                })
            })
            .collect();
        for (i, &(t, v, h)) in spans.iter().enumerate() {
            self.speeds.push(v);
            if let Some(&(t2, v2, h2)) = spans.get(i + k) {
                let dt = t2 - t;
                if dt > 0.0 {
                    self.accels.push(((v2 - v) / dt).abs());
                    if let (Some(h), Some(h2)) = (h, h2) {
                        self.rates.push(
                            ((h2 - h).sin().atan2((h2 - h).cos()) / dt)
                                .abs()
                                .to_degrees(),
                        );
                    }
                }
            }
        }
    }

    /// The summaries at baseline `k` (consumes the values).
    pub fn finish(self, k: usize) -> MotionStats {
        MotionStats {
            baseline_steps: k,
            speed_mps: summary(self.speeds),
            accel_mps2: summary(self.accels),
            heading_rate_dps: summary(self.rates),
        }
    }
}

/// The focal track of a scenario as (time s, position) pairs of its recorded steps.
pub fn focal_points(s: &Scenario) -> Vec<(f64, Point2)> {
    let f = s.focal_track();
    s.timestamps_s
        .iter()
        .zip(&f.states)
        .filter_map(|(&t, st)| st.map(|st| (t, st.position)))
        .collect()
}

/// Statistics over the focal tracks of `scenarios` at baseline `k` frames.
pub fn motion_stats_at<'a>(
    scenarios: impl IntoIterator<Item = &'a Scenario>,
    k: usize,
) -> MotionStats {
    let mut values = MotionValues::default();
    for s in scenarios {
        values.add_track(&focal_points(s), k);
    }
    values.finish(k)
}

/// Statistics over the focal tracks of `scenarios` at [`BASELINE_STEPS`].
pub fn motion_stats<'a>(scenarios: impl IntoIterator<Item = &'a Scenario>) -> MotionStats {
    motion_stats_at(scenarios, BASELINE_STEPS)
}

/// The header of the motion-statistics Markdown table (`motion-stats`, `synth-fit`).
pub const MOTION_TABLE_HEADER: &str = "| data | tracks | baseline s | speed m/s median | p95 | accel m/s² median | p95 | heading rate °/s median | p95 |\n|---|---|---|---|---|---|---|---|---|";

/// One Markdown row per baseline of a data set's statistics (`step_s`: seconds
/// per frame), each ending in a newline. A summary over no value shows "–".
pub fn motion_table_rows(data: &str, tracks: usize, rows: &[MotionStats], step_s: f64) -> String {
    let cells = |s: &Summary, decimals: usize| -> [String; 2] {
        if s.count == 0 {
            ["–".to_string(), "–".to_string()]
        } else {
            [
                format!("{:.decimals$}", s.median),
                format!("{:.decimals$}", s.p95),
            ]
        }
    };
    rows.iter()
        .map(|m| {
            let [sm, sp] = cells(&m.speed_mps, 2);
            let [am, ap] = cells(&m.accel_mps2, 2);
            let [hm, hp] = cells(&m.heading_rate_dps, 1);
            format!(
                "| {data} | {tracks} | {:.1} | {sm} | {sp} | {am} | {ap} | {hm} | {hp} |\n",
                m.baseline_steps as f64 * step_s,
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_baseline_without_values_shows_dashes() {
        let empty = MotionValues::default().finish(10);
        let row = motion_table_rows("x", 3, &[empty], 0.1);
        assert_eq!(row, "| x | 3 | 1.0 | – | – | – | – | – | – |\n");
        let mut values = MotionValues::default();
        let track: Vec<(f64, Point2)> = (0..20)
            .map(|k| (0.1 * k as f64, Point2::new(k as f64, 0.0)))
            .collect();
        values.add_track(&track, 1);
        let row = motion_table_rows("x", 1, &[values.finish(1)], 0.1);
        assert!(
            row.starts_with("| x | 1 | 0.1 | 10.00 | 10.00 | 0.00 |"),
            "{row}"
        );
    }
}
