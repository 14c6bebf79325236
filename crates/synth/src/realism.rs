//! What makes the synthetic recordings look like a real tracker's output:
//! tracking noise ([`NoiseModel`]), recorder timing ([`TimingModel`]), track
//! visibility ([`VisibilityModel`]) and other road users ([`RoadUsers`]).
//!
//! The defaults ([`Realism::default`]) were fitted to the 24 shared Argoverse 1
//! scenarios with `frenetshift synth-fit` ([`crate::fit`]); [`Realism::clean`]
//! switches everything off (3 cm white noise, exact 10 Hz, every object seen
//! whenever it exists, vehicles only): the benchmark before realism was added.

use common::SplitMix64;
use frenet::Point2;
use serde::{Deserialize, Serialize};

pub use crate::users::RoadUsers;

/// Standard normal draw (Box–Muller).
pub fn gaussian(rng: &mut SplitMix64) -> f64 {
    let u1 = rng.unit().max(1e-300);
    let u2 = rng.unit();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Tracking noise of recorded positions.
///
/// Per track, two first-order Gauss–Markov processes (exponentially correlated,
/// stationary standard deviations `along_m` and `across_m`, correlation time
/// `tau_s`) displace the position along and across the object's true heading,
/// plus isotropic white noise `white_m` per frame. A tracked box's heading
/// error moves its centre mostly across the heading, which is why the two axes
/// differ; Argoverse 1 records no heading, so that is where heading noise shows.
/// The ego vehicle (`AV`) has its own white noise `av_white_m` (localisation).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct NoiseModel {
    /// Stationary std of the correlated error along the heading, metres.
    pub along_m: f64,
    /// Stationary std of the correlated error across the heading, metres.
    pub across_m: f64,
    /// Correlation time of both, seconds.
    pub tau_s: f64,
    /// White noise per frame and axis, metres.
    pub white_m: f64,
    /// White noise of the `AV` track per frame and axis, metres.
    pub av_white_m: f64,
}

impl NoiseModel {
    /// 3 cm white noise everywhere (the clean benchmark).
    pub const CLEAN: NoiseModel = NoiseModel {
        along_m: 0.0,
        across_m: 0.0,
        tau_s: 1.0,
        white_m: 0.03,
        av_white_m: 0.03,
    };

    /// Noisy positions of one track: `poses[k]` = (true centre, heading rad) at
    /// frame time `times_s[k]`, `None` where the track is not recorded (the
    /// correlated error keeps evolving through gaps).
    pub fn apply(
        &self,
        rng: &mut SplitMix64,
        times_s: &[f64],
        poses: &[Option<(Point2, f64)>],
        av: bool,
    ) -> Vec<Option<Point2>> {
        let (sa, sc, white) = if av {
            (0.0, 0.0, self.av_white_m)
        } else {
            (self.along_m, self.across_m, self.white_m)
        };
        let correlated = sa > 0.0 || sc > 0.0;
        let (mut ea, mut ec) = if correlated {
            (sa * gaussian(rng), sc * gaussian(rng))
        } else {
            (0.0, 0.0)
        };
        let mut last_t: Option<f64> = None;
        poses
            .iter()
            .zip(times_s)
            .map(|(pose, &t)| {
                let (p, h) = (*pose)?;
                if correlated {
                    if let Some(t0) = last_t {
                        let phi = (-(t - t0).max(0.0) / self.tau_s.max(1e-9)).exp();
                        let q = (1.0 - phi * phi).max(0.0).sqrt();
                        ea = phi * ea + sa * q * gaussian(rng);
                        ec = phi * ec + sc * q * gaussian(rng);
                    }
                    last_t = Some(t);
                }
                let (c, s) = (h.cos(), h.sin());
                let (wx, wy) = if white > 0.0 {
                    (white * gaussian(rng), white * gaussian(rng))
                } else {
                    (0.0, 0.0)
                };
                Some(Point2::new(
                    p.x + ea * c - ec * s + wx,
                    p.y + ea * s + ec * c + wy,
                ))
            })
            .collect()
    }
}

/// Recorder timing: when the frames of a scenario were stamped.
///
/// Most Argoverse 1 scenarios are stamped at 10 Hz with a few milliseconds of
/// jitter; some come from a lagging recorder whose frame interval is longer by a
/// per-scenario factor that drifts within the scenario (intervals of 0.12–0.5 s).
/// Regular scenarios: `t_k = k·period + e_k − e_0`, `e_k ~ N(0, jitter_s²)`, and
/// each interval independently loses a frame (one extra period) with
/// `drop_prob`. Lagging scenarios (`lag_prob`): interval
/// `period · exp(L + x_k)`, `L ~ N(lag_log_mean, lag_log_std²)` clamped to
/// `[ln 1.05, ln 3]`, `x` an AR(1) with lag-1 correlation `lag_drift_corr` and
/// stationary std `lag_drift_std`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TimingModel {
    /// Nominal frame interval, seconds.
    pub period_s: f64,
    /// Std of a frame's timestamp around its nominal time, seconds.
    pub jitter_s: f64,
    /// Probability that an interval of a regular scenario spans a dropped frame.
    pub drop_prob: f64,
    /// Share of scenarios from a lagging recorder.
    pub lag_prob: f64,
    /// Mean of ln(interval factor) of a lagging scenario.
    pub lag_log_mean: f64,
    /// Std of ln(interval factor) across lagging scenarios.
    pub lag_log_std: f64,
    /// Std of ln(interval / scenario level) within a lagging scenario.
    pub lag_drift_std: f64,
    /// Lag-1 autocorrelation of that.
    pub lag_drift_corr: f64,
}

impl TimingModel {
    /// Exactly 10 Hz (the clean benchmark).
    pub const CLEAN: TimingModel = TimingModel {
        period_s: 0.1,
        jitter_s: 0.0,
        drop_prob: 0.0,
        lag_prob: 0.0,
        lag_log_mean: 0.0,
        lag_log_std: 0.0,
        lag_drift_std: 0.0,
        lag_drift_corr: 0.0,
    };

    /// Frame times of one scenario of `frames` frames, seconds from the first (0).
    pub fn draw(&self, rng: &mut SplitMix64, frames: usize) -> Vec<f64> {
        let p = self.period_s;
        let mut t = Vec::with_capacity(frames);
        if self.lag_prob > 0.0 && rng.unit() < self.lag_prob {
            let level = (self.lag_log_mean + self.lag_log_std * gaussian(rng))
                .clamp(1.05f64.ln(), 3.0f64.ln());
            let rho = self.lag_drift_corr.clamp(0.0, 0.999);
            let q = self.lag_drift_std * (1.0 - rho * rho).sqrt();
            let mut x = self.lag_drift_std * gaussian(rng);
            let mut now = 0.0;
            for k in 0..frames {
                t.push(now);
                if k + 1 < frames {
                    now += p * (level + x).exp().clamp(0.2, 6.0);
                    x = rho * x + q * gaussian(rng);
                }
            }
            return t;
        }
        let mut nominal = 0.0;
        let mut e0 = 0.0;
        for k in 0..frames {
            let e = if self.jitter_s > 0.0 {
                self.jitter_s * gaussian(rng)
            } else {
                0.0
            };
            if k == 0 {
                e0 = e;
            } else {
                nominal += p;
                if self.drop_prob > 0.0 && rng.unit() < self.drop_prob {
                    nominal += p;
                }
            }
            let prev = t.last().copied().unwrap_or(f64::NEG_INFINITY);
            // Stamps never go backwards: at least a fifth of a period apart.
            t.push((nominal + e - e0).max(prev + 0.2 * p));
        }
        t
    }
}

/// Which objects the tracker reports, frame by frame.
///
/// An object is reported only within `range_m` of the `AV`. A reported track is
/// lost in a frame with probability `loss_near` at the AV, rising linearly to
/// `loss_far` at `range_m`; a lost (or out-of-range) object is found again with
/// probability `reacquire` per frame, under a new track id with probability
/// `new_id` (otherwise the track resumes after a gap). The focal `AGENT` and
/// the `AV` are always fully observed, as in Argoverse.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct VisibilityModel {
    /// Tracking range around the AV, metres.
    pub range_m: f64,
    /// Per-frame loss probability at the AV.
    pub loss_near: f64,
    /// Per-frame loss probability at `range_m`.
    pub loss_far: f64,
    /// Per-frame probability that a lost object is found again.
    pub reacquire: f64,
    /// Probability that a found-again object gets a new track id.
    pub new_id: f64,
}

impl VisibilityModel {
    /// Every object seen whenever it exists (the clean benchmark).
    pub const CLEAN: VisibilityModel = VisibilityModel {
        range_m: 1.0e6,
        loss_near: 0.0,
        loss_far: 0.0,
        reacquire: 1.0,
        new_id: 0.0,
    };

    /// Splits one object's frames into reported tracks: returns per frame the
    /// fragment number (0, 1, …) under which the object is reported, or `None`.
    /// `poses[k]` is the object's centre at frame `k` (`None` if absent) and
    /// `av[k]` the AV's.
    pub fn apply(
        &self,
        rng: &mut SplitMix64,
        poses: &[Option<Point2>],
        av: &[Point2],
    ) -> Vec<Option<u32>> {
        let clean = self.loss_near <= 0.0 && self.loss_far <= 0.0 && self.range_m >= 1.0e6;
        if clean {
            return poses.iter().map(|p| p.map(|_| 0)).collect();
        }
        let mut fragment = 0u32;
        let mut seen = false;
        let mut tracked = false;
        poses
            .iter()
            .zip(av)
            .map(|(p, a)| {
                let d = p.map(|p| p.distance(*a))?;
                if d > self.range_m {
                    tracked = false;
                    return None;
                }
                if tracked {
                    let f = (d / self.range_m).clamp(0.0, 1.0);
                    let loss = self.loss_near + (self.loss_far - self.loss_near) * f;
                    if rng.unit() < loss {
                        tracked = false;
                        return None;
                    }
                } else if !seen {
                    seen = true;
                    tracked = true;
                } else {
                    if rng.unit() >= self.reacquire {
                        return None;
                    }
                    tracked = true;
                    if rng.unit() < self.new_id {
                        fragment += 1;
                    }
                }
                Some(fragment)
            })
            .collect()
    }
}

/// Everything that makes the recordings realistic (recorded in `synth.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Realism {
    /// Tracking noise.
    pub noise: NoiseModel,
    /// Frame timestamps.
    pub timing: TimingModel,
    /// Track visibility of `OTHERS`.
    pub visibility: VisibilityModel,
    /// Pedestrians, cyclists, parked vehicles.
    pub users: RoadUsers,
}

impl Realism {
    /// Everything off: the benchmark as it was before (`--clean`).
    pub fn clean() -> Self {
        Self {
            noise: NoiseModel::CLEAN,
            timing: TimingModel::CLEAN,
            visibility: VisibilityModel::CLEAN,
            users: RoadUsers::none(),
        }
    }

    /// Whether this is [`Realism::clean`].
    pub fn is_clean(&self) -> bool {
        *self == Self::clean()
    }
}

impl Default for Realism {
    /// The parameters fitted to the shared Argoverse 1 files (see the module doc).
    fn default() -> Self {
        Self {
            noise: FITTED_NOISE,
            timing: FITTED_TIMING,
            visibility: FITTED_VISIBILITY,
            users: RoadUsers::default(),
        }
    }
}

// Fitted with `frenetshift synth-fit ../shared/data/argoverse1` (24 real
// scenarios, 90 synthetic networks = 976 scenes, seed 1), rounded to 3 digits.

/// Tracking noise fitted by `frenetshift synth-fit` (see [`crate::fit`]): the
/// correlated error is along the heading; the fit found no across-heading part
/// (the real tracks' heading rates at 0.1 s are already matched by the white noise).
pub const FITTED_NOISE: NoiseModel = NoiseModel {
    along_m: 0.345,
    across_m: 0.0,
    tau_s: 0.52,
    white_m: 0.035,
    av_white_m: 0.0025,
};

/// Recorder timing fitted by `frenetshift synth-fit`.
pub const FITTED_TIMING: TimingModel = TimingModel {
    period_s: 0.1,
    jitter_s: 0.002,
    drop_prob: 0.0051,
    lag_prob: 0.333,
    lag_log_mean: 0.441,
    lag_log_std: 0.295,
    lag_drift_std: 0.199,
    lag_drift_corr: 0.625,
};

/// Track visibility fitted by `frenetshift synth-fit`.
pub const FITTED_VISIBILITY: VisibilityModel = VisibilityModel {
    range_m: 110.0,
    loss_near: 0.0,
    loss_far: 0.05,
    reacquire: 0.5,
    new_id: 0.95,
};
