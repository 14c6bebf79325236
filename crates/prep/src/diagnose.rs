//! Why a lane frame helps or fails on a scenario: how the reference-path
//! selections compare with the path the future actually follows.
//!
//! For one scenario with a ground-truth future ([`diagnose`]):
//!
//! * the **oracle** path is the candidate [`crate::select::rank_oracle`] ranks
//!   first on the whole focal track, future included (analysis only);
//! * the **Frenét+** selection ranks by S1 + S2 on the observed steps, the
//!   **argo-nt** one by observed points inside the lane polygons;
//! * the future **leaves** a path when its last point lies more than
//!   [`LEAVE_DISTANCE_M`] from it (distance to the foot of its Frenét projection);
//! * the **true route is in the top k** when one of the Frenét+ top-k candidates
//!   keeps the last future point within [`LEAVE_DISTANCE_M`];
//! * the top two Frenét+ candidates **tie** exactly (equal S1 + S2) or within
//!   [`TIE_RELATIVE`] of the best score;
//! * the **kinematic tie-break** chooses among the candidates within
//!   [`TIE_RELATIVE`] of the best score the one nearest to where the observed
//!   motion, continued at constant speed and yaw rate, is at the end of the
//!   horizon ([`kinematic_endpoint`]). It reads observed steps only.
//!
//! Candidates are the same list for every ranking, so the indices compare.

use frenet::{Point2, ReferencePath};
use scene::Scenario;
use serde::{Deserialize, Serialize};

use crate::candidates::{CandidateConfig, CandidatePath, candidate_paths};
use crate::select::{Ranked, rank, rank_in_lane_polygons, rank_oracle, tied};

/// Candidates within this fraction of the best S1 + S2 count as tied (defined
/// beside the tie filter, [`crate::select::tied`]).
pub use crate::select::TIE_RELATIVE;

/// The future leaves a path when its last point is farther than this, metres.
pub const LEAVE_DISTANCE_M: f64 = 3.0;
/// The window the kinematic extrapolation reads its speed and yaw rate from, seconds.
pub const KINEMATIC_WINDOW_S: f64 = 1.0;
/// A track's `s` *jumps* when it changes between two consecutive steps by more
/// than the point moved plus this, metres ([`track_jumps`]).
pub const JUMP_M: f64 = 10.0;

/// The diagnosis of one scenario.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PathDiagnosis {
    /// Candidate paths found.
    pub candidates: usize,
    /// Frenét+ (S1 + S2, observed) picks the oracle's path.
    pub frenet_is_oracle: bool,
    /// argo-nt (lane polygons, observed) picks the oracle's path.
    pub argo_is_oracle: bool,
    /// The kinematic tie-break picks the oracle's path.
    pub tie_break_is_oracle: bool,
    /// The future's last point is more than [`LEAVE_DISTANCE_M`] from the Frenét+ path.
    pub frenet_leaves: bool,
    /// … from the argo-nt path.
    pub argo_leaves: bool,
    /// … from the tie-broken path.
    pub tie_break_leaves: bool,
    /// One of the Frenét+ top-k keeps the future's last point within [`LEAVE_DISTANCE_M`].
    pub route_in_top_k: bool,
    /// One of all candidates does.
    pub route_in_candidates: bool,
    /// The two best Frenét+ scores are equal.
    pub tie_exact: bool,
    /// The second best Frenét+ score is within [`TIE_RELATIVE`] of the best.
    pub tie_within: bool,
    /// Distance of the future's last point from the Frenét+ path, metres.
    pub frenet_final_offset_m: f64,
    /// The focal track (observed and future), projected step by step onto the
    /// Frenét+ path, jumps in `s` ([`track_jumps`]): the path passes the same
    /// place twice (a loop around a roundabout), and the projection, exact
    /// both ways, puts the point on either pass.
    #[serde(default)]
    pub frenet_track_jumps: bool,
}

/// Whether `track`'s arc length along `path` (projected step by step, as the
/// normalizer does) changes between two consecutive steps by more than the
/// point moved plus [`JUMP_M`].
pub fn track_jumps(path: &ReferencePath, track: &[Point2]) -> bool {
    let mut sweep = path.sweep();
    let s: Vec<Option<f64>> = track
        .iter()
        .map(|&p| sweep.to_frenet(p).ok().map(|f| f.s))
        .collect();
    s.windows(2)
        .zip(track.windows(2))
        .any(|(w, p)| match (w[0], w[1]) {
            (Some(a), Some(b)) => (b - a).abs() > p[0].distance(p[1]) + JUMP_M,
            _ => false,
        })
}

/// Distance from `p` to the foot of its Frenét projection on `path`, metres
/// (`f64::INFINITY` when it cannot be projected).
fn offset_m(path: &ReferencePath, p: Point2) -> f64 {
    path.to_frenet(p)
        .and_then(|f| path.to_city(f.s, 0.0))
        .map_or(f64::INFINITY, |foot| foot.distance(p))
}

/// Where the observed motion continues to after `horizon_s`: speed and heading
/// from the displacement over the last [`KINEMATIC_WINDOW_S`], yaw rate from the
/// change of that heading against the window before, integrated every `step_s`.
/// `None` when fewer than a window and two steps are observed or the agent moved
/// less than 1 m in the last window.
pub fn kinematic_endpoint(observed: &[Point2], step_s: f64, horizon_s: f64) -> Option<Point2> {
    if !(step_s.is_finite() && step_s > 0.0 && horizon_s.is_finite() && horizon_s > 0.0) {
        return None;
    }
    let w = ((KINEMATIC_WINDOW_S / step_s).round() as usize).max(1);
    let n = observed.len();
    if n < w + 2 {
        return None;
    }
    // The last window b..c and the one before it a..b (shorter when fewer
    // steps are observed).
    let (ia, ib, ic) = ((n - 1).saturating_sub(2 * w), n - 1 - w, n - 1);
    let (a, b, c) = (observed[ia], observed[ib], observed[ic]);
    let window_s = w as f64 * step_s;
    let moved = c.distance(b);
    if moved < 1.0 || b.distance(a) < 1e-6 {
        return None;
    }
    let h1 = (c.y - b.y).atan2(c.x - b.x);
    let h0 = (b.y - a.y).atan2(b.x - a.x);
    // The chord headings belong to the middles of their windows.
    let between_s = (ic - ia) as f64 * step_s / 2.0;
    let yaw_rate = frenet::wrap_angle(h1 - h0) / between_s;
    // The chord of the last window is shorter than the arc driven.
    let half = (yaw_rate * window_s / 2.0).abs();
    let arc_per_chord = if half > 1e-9 { half / half.sin() } else { 1.0 };
    let speed = moved * arc_per_chord / window_s;
    let mut heading = h1 + yaw_rate * window_s / 2.0;
    let mut p = c;
    let steps = (horizon_s / step_s).round() as usize;
    for _ in 0..steps {
        heading += yaw_rate * step_s / 2.0;
        p = Point2::new(
            p.x + speed * step_s * heading.cos(),
            p.y + speed * step_s * heading.sin(),
        );
        heading += yaw_rate * step_s / 2.0;
    }
    Some(p)
}

/// The kinematic tie-break of a Frenét+ ranking: among the candidates within
/// [`TIE_RELATIVE`] of the best score, the one nearest to `endpoint`; the best
/// score when there is no endpoint or no tie. `ranked` is best first and not empty.
pub fn tie_break(
    candidates: &[CandidatePath],
    ranked: &[Ranked],
    endpoint: Option<Point2>,
) -> usize {
    let best = ranked[0];
    let Some(end) = endpoint else {
        return best.index;
    };
    let tied = tied(ranked);
    if tied.len() < 2 {
        return best.index;
    }
    tied.iter()
        .map(|r| (r.index, offset_m(&candidates[r.index].path, end)))
        .min_by(|x, y| x.1.total_cmp(&y.1))
        .map_or(best.index, |(i, _)| i)
}

/// Diagnoses the focal agent of `scenario`: `None` without a map, a complete
/// observed history and future, or any candidate path. `top_k` as in
/// [`crate::NormalizerConfig::top_k`].
pub fn diagnose(
    scenario: &Scenario,
    config: &CandidateConfig,
    top_k: usize,
) -> Option<PathDiagnosis> {
    let map = scenario.map.as_ref()?;
    if !scenario.has_future() {
        return None;
    }
    let focal = scenario.focal_track();
    let obs = scenario.obs_steps;
    let track: Vec<Point2> = (0..obs + scenario.pred_steps)
        .map(|t| focal.position(t))
        .collect::<Option<_>>()?;
    let observed = &track[..obs];
    let last = *track.last()?;
    let step_s = if scenario.step_hz > 0.0 {
        1.0 / scenario.step_hz
    } else {
        0.1
    };
    let horizon_s = scenario.pred_steps as f64 * step_s;
    let candidates = candidate_paths(map, observed, step_s, horizon_s, config).paths;
    if candidates.is_empty() {
        return None;
    }
    let frenet = rank(&candidates, observed);
    let argo = rank_in_lane_polygons(&candidates, observed);
    let oracle = rank_oracle(&candidates, &track)[0].index;
    let tie_broken = tie_break(
        &candidates,
        &frenet,
        kinematic_endpoint(observed, step_s, horizon_s),
    );
    let offsets: Vec<f64> = candidates.iter().map(|c| offset_m(&c.path, last)).collect();
    let leaves = |i: usize| offsets[i] > LEAVE_DISTANCE_M;
    let (best, second) = (frenet[0].score, frenet.get(1).map(|r| r.score));
    Some(PathDiagnosis {
        candidates: candidates.len(),
        frenet_is_oracle: frenet[0].index == oracle,
        argo_is_oracle: argo[0].index == oracle,
        tie_break_is_oracle: tie_broken == oracle,
        frenet_leaves: leaves(frenet[0].index),
        argo_leaves: leaves(argo[0].index),
        tie_break_leaves: leaves(tie_broken),
        route_in_top_k: frenet.iter().take(top_k.max(1)).any(|r| !leaves(r.index)),
        route_in_candidates: offsets.iter().any(|&d| d <= LEAVE_DISTANCE_M),
        tie_exact: second.is_some_and(|s| s == best),
        tie_within: tied(&frenet).len() >= 2,
        frenet_final_offset_m: offsets[frenet[0].index],
        frenet_track_jumps: track_jumps(&candidates[frenet[0].index].path, &track),
    })
}

/// Counts of [`PathDiagnosis`] flags over a group of scenarios.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosisCounts {
    /// Scenarios diagnosed.
    pub scenarios: usize,
    /// Scenarios skipped: no map, no future or no candidate path.
    pub undiagnosed: usize,
    /// Candidate paths, summed.
    pub candidates: usize,
    /// Flags set, by [`PathDiagnosis`] field name.
    pub frenet_is_oracle: usize,
    /// See [`PathDiagnosis::argo_is_oracle`].
    pub argo_is_oracle: usize,
    /// See [`PathDiagnosis::tie_break_is_oracle`].
    pub tie_break_is_oracle: usize,
    /// See [`PathDiagnosis::frenet_leaves`].
    pub frenet_leaves: usize,
    /// See [`PathDiagnosis::argo_leaves`].
    pub argo_leaves: usize,
    /// See [`PathDiagnosis::tie_break_leaves`].
    pub tie_break_leaves: usize,
    /// See [`PathDiagnosis::route_in_top_k`].
    pub route_in_top_k: usize,
    /// See [`PathDiagnosis::route_in_candidates`].
    pub route_in_candidates: usize,
    /// See [`PathDiagnosis::tie_exact`].
    pub tie_exact: usize,
    /// See [`PathDiagnosis::tie_within`].
    pub tie_within: usize,
    /// See [`PathDiagnosis::frenet_track_jumps`].
    #[serde(default)]
    pub frenet_track_jumps: usize,
}

impl DiagnosisCounts {
    /// Adds one scenario (`None`: not diagnosed).
    pub fn add(&mut self, d: Option<&PathDiagnosis>) {
        let Some(d) = d else {
            self.undiagnosed += 1;
            return;
        };
        self.scenarios += 1;
        self.candidates += d.candidates;
        let flag = |x: &mut usize, b: bool| *x += usize::from(b);
        flag(&mut self.frenet_is_oracle, d.frenet_is_oracle);
        flag(&mut self.argo_is_oracle, d.argo_is_oracle);
        flag(&mut self.tie_break_is_oracle, d.tie_break_is_oracle);
        flag(&mut self.frenet_leaves, d.frenet_leaves);
        flag(&mut self.argo_leaves, d.argo_leaves);
        flag(&mut self.tie_break_leaves, d.tie_break_leaves);
        flag(&mut self.route_in_top_k, d.route_in_top_k);
        flag(&mut self.route_in_candidates, d.route_in_candidates);
        flag(&mut self.tie_exact, d.tie_exact);
        flag(&mut self.tie_within, d.tie_within);
        flag(&mut self.frenet_track_jumps, d.frenet_track_jumps);
    }

    /// `count / scenarios` (0 for an empty group).
    pub fn rate(&self, count: usize) -> f64 {
        if self.scenarios == 0 {
            0.0
        } else {
            count as f64 / self.scenarios as f64
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_track_on_a_path_that_passes_twice_jumps_and_on_a_plain_one_does_not() {
        // A 20 m lead-in along +x, once around a circle of radius 16 m
        // tangent to it at the origin, then on along +x: the path passes the
        // origin at s = 20 and again at s ≈ 20 + 100.5.
        let mut loop_path: Vec<Point2> = (0..=10)
            .map(|i| Point2::new(-20.0 + 2.0 * i as f64, 0.0))
            .collect();
        for k in 1..=60 {
            let a = -std::f64::consts::FRAC_PI_2 + std::f64::consts::TAU * k as f64 / 60.0;
            loop_path.push(Point2::new(16.0 * a.cos(), 16.0 + 16.0 * a.sin()));
        }
        loop_path.extend((1..=10).map(|i| Point2::new(2.0 * i as f64, 0.0)));
        let looped = ReferencePath::new(&loop_path).expect("path");
        let plain =
            ReferencePath::new(&[Point2::new(-20.0, 0.0), Point2::new(40.0, 0.0)]).expect("path");
        // A track through the origin along +x at 1 m per step.
        let track: Vec<Point2> = (0..30)
            .map(|t| Point2::new(-15.0 + t as f64, 0.0))
            .collect();
        assert!(!track_jumps(&plain, &track));
        // Before the origin the track lies on the lead-in (s = 5 … 19); past
        // it, on the second pass (d = 0 there, ~x²/32 on the circle): s
        // leaps by the circle's length while the point moves 1 m.
        let mut sweep = looped.sweep();
        let s: Vec<f64> = track
            .iter()
            .map(|&p| sweep.to_frenet(p).expect("frenet").s)
            .collect();
        assert!(track_jumps(&looped, &track), "s along the track: {s:?}");
        assert!((s[14] - 19.0).abs() < 1e-6 && s[16] > 115.0, "{s:?}");
        // A slow track off the path's far side never comes near the second pass.
        let away: Vec<Point2> = (0..10)
            .map(|t| Point2::new(-15.0 + t as f64, -3.0))
            .collect();
        assert!(!track_jumps(&looped, &away));
    }

    #[test]
    fn kinematic_endpoint_continues_a_straight_line_and_a_circle() {
        let line: Vec<Point2> = (0..20).map(|t| Point2::new(t as f64, 0.0)).collect();
        let end = kinematic_endpoint(&line, 0.1, 3.0).expect("moving");
        assert!((end.x - 49.0).abs() < 1e-9 && end.y.abs() < 1e-9, "{end:?}");
        // 10 m/s on a circle of radius 20 m: 0.5 rad/s.
        let circle: Vec<Point2> = (0..20)
            .map(|t| {
                let a = 0.05 * t as f64;
                Point2::new(20.0 * a.sin(), 20.0 - 20.0 * a.cos())
            })
            .collect();
        let end = kinematic_endpoint(&circle, 0.1, 3.0).expect("moving");
        let a: f64 = 0.05 * 49.0;
        let truth = Point2::new(20.0 * a.sin(), 20.0 - 20.0 * a.cos());
        assert!(end.distance(truth) < 0.05, "{end:?} vs {truth:?}");
        // Standing still: no extrapolation.
        let still = vec![Point2::new(1.0, 1.0); 20];
        assert!(kinematic_endpoint(&still, 0.1, 3.0).is_none());
        assert!(kinematic_endpoint(&line[..11], 0.1, 3.0).is_none());
    }
}
