//! Fitting the realism layer ([`crate::realism`]) to real recordings
//! (`frenetshift synth-fit`).
//!
//! - **Timing** is fitted directly to the real timestamps, by moments: the share
//!   of scenarios whose median interval is over 5% above the period (lagging),
//!   the mean and std of their log level, the std and lag-1 autocorrelation of the
//!   log intervals around it; for the regular ones the clock jitter (robust std of
//!   the intervals / √2) and the share of intervals of 1.5 periods or more (drops).
//! - **Tracking noise** is fitted by simulation: the focal tracks of synthetic
//!   scenes (true motion, fitted timing) get noise from each candidate parameter
//!   set, and the candidate whose |acceleration| and |heading rate| medians and
//!   95th percentiles, at baselines of 0.1, 0.5 and 1 s at once ([`HORIZONS`]),
//!   are closest to the real focal tracks' in squared log ratio wins: a grid, then
//!   coordinate refinement. The same random numbers serve every candidate, so the
//!   comparison is between parameters, not draws. The AV's white noise is fitted
//!   the same way on the AV tracks.
//! - **Visibility** is fitted by simulation too, to the shares of real `OTHERS`
//!   tracks that are complete, start late, end early, have a gap, and are short,
//!   medium or long (chi-square distance).

use common::SplitMix64;
use frenet::Point2;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use scene::{Scenario, TrackCategory};
use serde::Serialize;

use crate::realism::{NoiseModel, Realism, TimingModel, VisibilityModel};
use crate::stats::{HORIZONS, MotionStats, MotionValues};
use crate::{CleanScene, SynthConfig};

/// Tracks as (time s, position) pairs of their recorded frames.
type Points = Vec<(f64, Point2)>;
/// A track's frame times (s) and true (centre, heading rad) per frame.
type TrueTrack = (Vec<f64>, Vec<Option<(Point2, f64)>>);

/// What the fit matches, taken from real scenarios.
#[derive(Clone, Debug)]
pub struct RealTargets {
    /// Focal tracks.
    pub focal: Vec<Points>,
    /// AV tracks.
    pub av: Vec<Points>,
    /// Each scenario's timestamps, seconds.
    pub timestamps: Vec<Vec<f64>>,
    /// Visibility of the `OTHERS` tracks.
    pub visibility: VisibilityStats,
}

fn points_of(s: &Scenario, t: &scene::Track) -> Points {
    s.timestamps_s
        .iter()
        .zip(&t.states)
        .filter_map(|(&time, st)| st.map(|st| (time, st.position)))
        .collect()
}

impl RealTargets {
    /// Collects the targets from real scenarios.
    pub fn from_scenarios(scenarios: &[Scenario]) -> Self {
        let mut masks = Vec::new();
        let mut focal = Vec::new();
        let mut av = Vec::new();
        for s in scenarios {
            for t in &s.tracks {
                match t.category {
                    TrackCategory::Focal => focal.push(points_of(s, t)),
                    TrackCategory::Av => av.push(points_of(s, t)),
                    _ => masks.push(t.valid_mask()),
                }
            }
        }
        Self {
            focal,
            av,
            timestamps: scenarios.iter().map(|s| s.timestamps_s.clone()).collect(),
            visibility: VisibilityStats::of(masks.iter().map(Vec::as_slice), scenarios.len()),
        }
    }
}

/// Shares of `OTHERS` tracks by how they are observed over a scenario.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct VisibilityStats {
    /// Tracks counted.
    pub tracks: usize,
    /// Tracks per scenario.
    pub per_scenario: f64,
    /// Observed at every frame.
    pub complete: f64,
    /// First observed after the first frame.
    pub starts_late: f64,
    /// Last observed before the last frame.
    pub ends_early: f64,
    /// With at least one missing frame between their first and last.
    pub with_gap: f64,
    /// Observed at fewer than 5 frames.
    pub short: f64,
    /// Observed at 5–19 frames.
    pub medium: f64,
    /// Observed at 20 frames or more, but not all.
    pub long: f64,
}

impl VisibilityStats {
    /// The shares over validity masks (one per track, all of the same length).
    pub fn of<'a>(masks: impl Iterator<Item = &'a [bool]>, scenarios: usize) -> Self {
        let mut c = [0usize; 8];
        for m in masks {
            let (Some(first), Some(last)) = (m.iter().position(|&v| v), m.iter().rposition(|&v| v))
            else {
                continue;
            };
            let n = m.iter().filter(|&&v| v).count();
            c[0] += 1;
            c[1] += usize::from(n == m.len());
            c[2] += usize::from(first > 0);
            c[3] += usize::from(last + 1 < m.len());
            c[4] += usize::from(n < last - first + 1);
            c[5] += usize::from(n < 5);
            c[6] += usize::from((5..20).contains(&n));
            c[7] += usize::from(n >= 20 && n < m.len());
        }
        let f = |k: usize| c[k] as f64 / c[0].max(1) as f64;
        Self {
            tracks: c[0],
            per_scenario: c[0] as f64 / scenarios.max(1) as f64,
            complete: f(1),
            starts_late: f(2),
            ends_early: f(3),
            with_gap: f(4),
            short: f(5),
            medium: f(6),
            long: f(7),
        }
    }

    fn shares(&self) -> [f64; 7] {
        [
            self.complete,
            self.starts_late,
            self.ends_early,
            self.with_gap,
            self.short,
            self.medium,
            self.long,
        ]
    }

    /// Chi-square distance of `self` (synthetic) from `real`.
    pub fn distance(&self, real: &VisibilityStats) -> f64 {
        let n = real.tracks.max(1) as f64;
        self.shares()
            .iter()
            .zip(real.shares())
            .map(|(s, r)| {
                let p = r.clamp(0.01, 0.99);
                (s - r).powi(2) / (p * (1.0 - p) / n)
            })
            .sum()
    }
}

/// Fits [`TimingModel`] to real scenarios' timestamps (see the module doc).
pub fn fit_timing(timestamps: &[Vec<f64>], period_s: f64) -> TimingModel {
    let intervals = |t: &Vec<f64>| -> Vec<f64> { t.windows(2).map(|w| w[1] - w[0]).collect() };
    let median = |v: &[f64]| crate::stats::summary(v.to_vec()).median;
    let mut levels = Vec::new();
    let mut drift: Vec<Vec<f64>> = Vec::new();
    let mut regular = Vec::new();
    for t in timestamps.iter().filter(|t| t.len() > 2) {
        let d = intervals(t);
        let m = median(&d);
        if m > 1.05 * period_s {
            levels.push((m / period_s).ln());
            drift.push(d.iter().map(|x| (x.max(1e-6) / m).ln()).collect());
        } else {
            regular.extend(d);
        }
    }
    let n = timestamps.iter().filter(|t| t.len() > 2).count();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let std = |v: &[f64]| {
        let m = mean(v);
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len().max(2) - 1) as f64).sqrt()
    };
    let all_drift: Vec<f64> = drift.iter().flatten().copied().collect();
    let drift_std = std(&all_drift);
    let (mut num, mut den) = (0.0, 0.0);
    for d in &drift {
        for w in d.windows(2) {
            num += w[0] * w[1];
        }
        den += d.iter().map(|x| x * x).sum::<f64>();
    }
    let normal: Vec<f64> = regular
        .iter()
        .copied()
        .filter(|&d| d < 1.5 * period_s)
        .collect();
    let m = median(&normal);
    let mad = median(&normal.iter().map(|d| (d - m).abs()).collect::<Vec<_>>());
    TimingModel {
        period_s,
        jitter_s: 1.4826 * mad / std::f64::consts::SQRT_2,
        drop_prob: (regular.len() - normal.len()) as f64 / regular.len().max(1) as f64,
        lag_prob: levels.len() as f64 / n.max(1) as f64,
        lag_log_mean: mean(&levels),
        lag_log_std: if levels.len() > 1 { std(&levels) } else { 0.0 },
        lag_drift_std: drift_std,
        lag_drift_corr: if den > 0.0 {
            (num / den).clamp(0.0, 0.99)
        } else {
            0.0
        },
    }
}

/// Motion statistics at every [`HORIZONS`] baseline.
fn motion_at_horizons(tracks: &[Points]) -> Vec<MotionStats> {
    HORIZONS
        .iter()
        .map(|&k| {
            let mut v = MotionValues::default();
            for t in tracks {
                v.add_track(t, k);
            }
            v.finish(k)
        })
        .collect()
}

/// Squared log ratios of |acceleration| and |heading rate| medians and p95s, summed over horizons.
fn motion_loss(syn: &[MotionStats], real: &[MotionStats]) -> f64 {
    let l = |a: f64, b: f64| (a.max(1e-6) / b.max(1e-6)).ln().powi(2);
    syn.iter()
        .zip(real)
        .map(|(s, r)| {
            l(s.accel_mps2.median, r.accel_mps2.median)
                + l(s.accel_mps2.p95, r.accel_mps2.p95)
                + l(s.heading_rate_dps.median, r.heading_rate_dps.median)
                + l(s.heading_rate_dps.p95, r.heading_rate_dps.p95)
        })
        .sum()
}

/// True (poses, times) of the tracks of one role in the scenes.
fn true_tracks(scenes: &[CleanScene], index: usize) -> Vec<TrueTrack> {
    scenes
        .iter()
        .map(|s| (s.times_s.clone(), s.tracks[index].poses.clone()))
        .collect()
}

/// The tracks with `noise` applied (the same draws for every call with the same `seed`).
fn noisy(noise: &NoiseModel, tracks: &[TrueTrack], av: bool, seed: u64) -> Vec<Points> {
    let mut rng = SplitMix64::new(seed);
    tracks
        .iter()
        .map(|(times, poses)| {
            noise
                .apply(&mut rng, times, poses, av)
                .into_iter()
                .zip(times)
                .filter_map(|(p, &t)| p.map(|p| (t, p)))
                .collect()
        })
        .collect()
}

/// One row of the realism table: a data set's motion statistics at every horizon.
#[derive(Clone, Debug, Serialize)]
pub struct MotionRow {
    /// Which data.
    pub data: String,
    /// Tracks.
    pub tracks: usize,
    /// At each of [`HORIZONS`].
    pub horizons: Vec<MotionStats>,
}

/// Interval quantiles of a set of scenarios' timestamps.
#[derive(Clone, Debug, Serialize)]
pub struct TimingRow {
    /// Which data.
    pub data: String,
    /// Quantiles 5, 25, 50, 75, 95, 99 % of the frame intervals, seconds.
    pub interval_quantiles_s: [f64; 6],
    /// Median and 95th percentile of the scenario duration, seconds.
    pub duration_s: (f64, f64),
}

fn timing_row(data: &str, timestamps: &[Vec<f64>]) -> TimingRow {
    let mut d: Vec<f64> = timestamps
        .iter()
        .flat_map(|t| t.windows(2).map(|w| w[1] - w[0]))
        .collect();
    d.sort_unstable_by(f64::total_cmp);
    let q = |v: &[f64], p: f64| {
        if v.is_empty() {
            0.0
        } else {
            v[((v.len() - 1) as f64 * p).round() as usize]
        }
    };
    let mut spans: Vec<f64> = timestamps
        .iter()
        .filter_map(|t| Some(t.last()? - t.first()?))
        .collect();
    spans.sort_unstable_by(f64::total_cmp);
    TimingRow {
        data: data.into(),
        interval_quantiles_s: [0.05, 0.25, 0.5, 0.75, 0.95, 0.99].map(|p| q(&d, p)),
        duration_s: (q(&spans, 0.5), q(&spans, 0.95)),
    }
}

/// What `synth-fit` found.
#[derive(Clone, Debug, Serialize)]
pub struct FitReport {
    /// Real scenarios used.
    pub real_scenarios: usize,
    /// Synthetic scenes simulated for the fit.
    pub synthetic_scenes: usize,
    /// The fitted realism layer (road users at their defaults).
    pub realism: Realism,
    /// Motion-statistics loss of the clean and the fitted noise.
    pub noise_loss: (f64, f64),
    /// Visibility distance of the clean and the fitted model.
    pub visibility_loss: (f64, f64),
    /// Focal motion: real, synthetic clean, synthetic fitted.
    pub motion: Vec<MotionRow>,
    /// Frame intervals: real, synthetic fitted.
    pub timing: Vec<TimingRow>,
    /// `OTHERS` visibility: real, synthetic clean, synthetic fitted.
    pub visibility: Vec<(String, VisibilityStats)>,
}

impl FitReport {
    /// The comparison tables as Markdown (motion at every baseline, timing,
    /// visibility), each table after a blank line.
    pub fn tables_markdown(&self) -> String {
        let mut s = format!("\n{}\n", crate::stats::MOTION_TABLE_HEADER);
        for row in &self.motion {
            s += &crate::stats::motion_table_rows(&row.data, row.tracks, &row.horizons, 0.1);
        }
        s += "\n| timing | interval p5 | p25 | p50 | p75 | p95 | p99 | duration median | p95 |\n|---|---|---|---|---|---|---|---|---|\n";
        for t in &self.timing {
            let q = t.interval_quantiles_s;
            s += &format!(
                "| {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.2} | {:.2} |\n",
                t.data, q[0], q[1], q[2], q[3], q[4], q[5], t.duration_s.0, t.duration_s.1
            );
        }
        s += &format!(
            "\nvisibility distance (chi-square): clean {:.1}, fitted {:.1}\n\
             | OTHERS | tracks | per scenario | complete | start late | end early | gap | <5 frames | 5–19 | ≥20 partial |\n|---|---|---|---|---|---|---|---|---|---|\n",
            self.visibility_loss.0, self.visibility_loss.1
        );
        for (name, v) in &self.visibility {
            s += &format!(
                "| {name} | {} | {:.1} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |\n",
                v.tracks,
                v.per_scenario,
                v.complete,
                v.starts_late,
                v.ends_early,
                v.with_gap,
                v.short,
                v.medium,
                v.long
            );
        }
        s.truncate(s.trim_end().len());
        s
    }
}

fn bar(len: usize, what: &str, progress: bool) -> ProgressBar {
    let b = if progress {
        ProgressBar::new(len as u64)
    } else {
        ProgressBar::hidden()
    };
    if let Ok(style) = ProgressStyle::with_template(&format!("{what} [{{bar:40}}] {{pos}}/{{len}}"))
    {
        b.set_style(style.progress_chars("=> "));
    }
    b
}

/// The best of `candidates` by `loss`, evaluated in parallel (ties: the first).
fn best<T: Copy + Send + Sync>(
    candidates: &[T],
    loss: impl Fn(&T) -> f64 + Sync,
    progress: &ProgressBar,
) -> (T, f64) {
    let losses: Vec<f64> = candidates
        .par_iter()
        .map(|c| {
            let l = loss(c);
            progress.inc(1);
            l
        })
        .collect();
    let (i, l) = losses
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1).then(a.0.cmp(&b.0)))
        .map(|(i, &l)| (i, l))
        .unwrap_or((0, f64::INFINITY));
    (candidates[i], l)
}

/// Fits the tracking noise to the real focal tracks (grid, then refinement).
fn fit_noise(
    real: &[MotionStats],
    focal: &[TrueTrack],
    seed: u64,
    progress: bool,
) -> (NoiseModel, f64) {
    let sigmas = [0.0, 0.03, 0.06, 0.1, 0.15, 0.2, 0.3];
    let taus = [0.2, 0.4, 0.8, 1.6, 3.2];
    let whites = [0.0, 0.01, 0.02, 0.04, 0.07];
    let mut grid = Vec::new();
    for &along_m in &sigmas {
        for &across_m in &sigmas {
            for &tau_s in &taus {
                for &white_m in &whites {
                    grid.push(NoiseModel {
                        along_m,
                        across_m,
                        tau_s,
                        white_m,
                        av_white_m: 0.0,
                    });
                }
            }
        }
    }
    let loss =
        |n: &NoiseModel| motion_loss(&motion_at_horizons(&noisy(n, focal, false, seed)), real);
    let b = bar(grid.len() + 4 * 4 * 6, "noise fit", progress);
    let (mut m, mut l) = best(&grid, loss, &b);
    // Coordinate refinement: each parameter ×/÷ 1.15 and 1.3, four rounds.
    for _ in 0..4 {
        for axis in 0..4 {
            let cands: Vec<NoiseModel> = [1.0 / 1.3, 1.0 / 1.15, 1.15, 1.3, 0.0, 0.0]
                .iter()
                .enumerate()
                .map(|(i, &f)| {
                    let mut c = m;
                    let v = match axis {
                        0 => &mut c.along_m,
                        1 => &mut c.across_m,
                        2 => &mut c.tau_s,
                        _ => &mut c.white_m,
                    };
                    // The last two: nudge a zero parameter off zero, or keep it.
                    *v = match i {
                        4 if *v == 0.0 => 0.01,
                        4 | 5 => *v,
                        _ => *v * f,
                    };
                    c
                })
                .collect();
            let (c, cl) = best(&cands, loss, &b);
            if cl < l {
                (m, l) = (c, cl);
            }
        }
    }
    b.finish_and_clear();
    (m, l)
}

/// Fits the AV's white noise to the real AV tracks.
fn fit_av_noise(real: &[MotionStats], av: &[TrueTrack], seed: u64) -> f64 {
    let cands: Vec<f64> = (0..=20).map(|i| 0.0025 * i as f64).collect();
    let loss = |w: &f64| {
        let n = NoiseModel {
            av_white_m: *w,
            ..NoiseModel::CLEAN
        };
        motion_loss(&motion_at_horizons(&noisy(&n, av, true, seed)), real)
    };
    best(&cands, loss, &ProgressBar::hidden()).0
}

/// Per scene: the AV's centres and each `OTHERS` object's centres per frame.
type VisibilityInput = Vec<(Vec<Point2>, Vec<Vec<Option<Point2>>>)>;

fn visibility_input(scenes: &[CleanScene]) -> VisibilityInput {
    scenes
        .iter()
        .map(|s| {
            let av = s.tracks[0].poses.iter().flatten().map(|p| p.0).collect();
            let others = s.tracks[2..]
                .iter()
                .map(|t| t.poses.iter().map(|p| p.map(|p| p.0)).collect())
                .collect();
            (av, others)
        })
        .collect()
}

/// Visibility statistics of the scenes under `model` (fixed draws for a fixed `seed`).
fn visibility_of(model: &VisibilityModel, input: &VisibilityInput, seed: u64) -> VisibilityStats {
    let mut rng = SplitMix64::new(seed);
    let mut masks: Vec<Vec<bool>> = Vec::new();
    for (av, others) in input {
        for o in others {
            let frags = model.apply(&mut rng, o, av);
            if let Some(last) = frags.iter().flatten().copied().max() {
                for f in 0..=last {
                    let m: Vec<bool> = frags.iter().map(|&g| g == Some(f)).collect();
                    if m.iter().any(|&v| v) {
                        masks.push(m);
                    }
                }
            }
        }
    }
    VisibilityStats::of(masks.iter().map(Vec::as_slice), input.len())
}

fn fit_visibility(
    real: &VisibilityStats,
    input: &VisibilityInput,
    seed: u64,
    progress: bool,
) -> (VisibilityModel, f64) {
    let mut grid = Vec::new();
    for range_m in [50.0, 70.0, 90.0, 110.0, 130.0] {
        for loss_near in [0.0, 0.004, 0.01, 0.02] {
            for loss_far in [0.02, 0.05, 0.1, 0.2, 0.35] {
                for reacquire in [0.1, 0.25, 0.5] {
                    for new_id in [0.5, 0.8, 0.95] {
                        grid.push(VisibilityModel {
                            range_m,
                            loss_near,
                            loss_far,
                            reacquire,
                            new_id,
                        });
                    }
                }
            }
        }
    }
    let b = bar(grid.len(), "visibility fit", progress);
    let r = best(&grid, |m| visibility_of(m, input, seed).distance(real), &b);
    b.finish_and_clear();
    r
}

/// Fits the realism layer to `real` scenarios, simulating `networks` synthetic
/// networks (all families) with `seed`.
pub fn fit(real: &[Scenario], networks: usize, seed: u64, progress: bool) -> FitReport {
    let targets = RealTargets::from_scenarios(real);
    let timing = fit_timing(&targets.timestamps, crate::traffic::STEP_S);
    let config = SynthConfig {
        seed,
        realism: Realism {
            timing,
            ..Realism::default()
        },
        ..SynthConfig::default()
    };
    let scenes: Vec<CleanScene> = (0..networks)
        .into_par_iter()
        .flat_map_iter(|k| crate::clean_scenes(k, &config))
        .collect();
    let real_focal = motion_at_horizons(&targets.focal);
    let real_av = motion_at_horizons(&targets.av);
    let focal = true_tracks(&scenes, 1);
    let av = true_tracks(&scenes, 0);
    let noise_seed = seed ^ 0x0005_EED0_FF17;
    let (mut noise, noise_loss) = fit_noise(&real_focal, &focal, noise_seed, progress);
    noise.av_white_m = fit_av_noise(&real_av, &av, noise_seed);
    let clean_loss = motion_loss(
        &motion_at_horizons(&noisy(&NoiseModel::CLEAN, &focal, false, noise_seed)),
        &real_focal,
    );
    let input = visibility_input(&scenes);
    let vis_seed = seed ^ 0x0B5E_55ED;
    let (visibility, vis_loss) = fit_visibility(&targets.visibility, &input, vis_seed, progress);
    let vis_clean = visibility_of(&VisibilityModel::CLEAN, &input, vis_seed);
    let vis_fitted = visibility_of(&visibility, &input, vis_seed);
    let syn_times: Vec<Vec<f64>> = scenes.iter().map(|s| s.times_s.clone()).collect();
    let motion = vec![
        MotionRow {
            data: "real focal".into(),
            tracks: targets.focal.len(),
            horizons: real_focal,
        },
        MotionRow {
            data: "synthetic focal, clean".into(),
            tracks: focal.len(),
            horizons: motion_at_horizons(&noisy(&NoiseModel::CLEAN, &focal, false, noise_seed)),
        },
        MotionRow {
            data: "synthetic focal, fitted".into(),
            tracks: focal.len(),
            horizons: motion_at_horizons(&noisy(&noise, &focal, false, noise_seed)),
        },
        MotionRow {
            data: "real AV".into(),
            tracks: targets.av.len(),
            horizons: real_av,
        },
        MotionRow {
            data: "synthetic AV, fitted".into(),
            tracks: av.len(),
            horizons: motion_at_horizons(&noisy(&noise, &av, true, noise_seed)),
        },
    ];
    FitReport {
        real_scenarios: real.len(),
        synthetic_scenes: scenes.len(),
        realism: Realism {
            noise,
            timing,
            visibility,
            ..Realism::default()
        },
        noise_loss: (clean_loss, noise_loss),
        visibility_loss: (vis_clean.distance(&targets.visibility), vis_loss),
        motion,
        timing: vec![
            timing_row("real", &targets.timestamps),
            timing_row("synthetic, fitted", &syn_times),
        ],
        visibility: vec![
            ("real".into(), targets.visibility),
            ("synthetic, clean".into(), vis_clean),
            ("synthetic, fitted".into(), vis_fitted),
        ],
    }
}
