//! Reference-path selection (paper, Section V-A): score every candidate by
//! S1 + S2 on the **observed** positions and rank them.
//!
//! For candidate `j` and observed points `x_1..x_T` with projections `p_j(x_t)`
//! (the foot of the Frenét normal, `to_city(s, 0)`):
//!
//! * `S1 = 1 / (mean_t |x_t − p_j(x_t)| + ε)`: closeness;
//! * translate the candidate by `x_T − p_j(x_T)` so that it passes through the
//!   last observed point; `S2 = 1 / (mean_t dist(x_t, translated path) + ε)`:
//!   shape similarity;
//! * score `S1 + S2`; rank by score, ties by candidate order (deterministic).
//!
//! `ε` ([`SCORE_EPS_M`]) keeps the scores finite when a trajectory lies exactly on
//! a path. [`rank_oracle`] scores on a whole track, future included: for analysis
//! only, never for evaluation.

use frenet::{Point2, ReferencePath};
use scene::Scenario;

use crate::candidates::{CandidateConfig, CandidatePath, Candidates, candidate_paths};
use crate::frame::Ranking;

/// Added to each mean distance before inverting it, metres: caps a score term at 100.
pub const SCORE_EPS_M: f64 = 0.01;
/// Candidates within this fraction of the best S1 + S2 count as tied ([`tied`]).
pub const TIE_RELATIVE: f64 = 0.01;

/// One candidate's scores.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ranked {
    /// Index into the candidate list.
    pub index: usize,
    /// Closeness term S1, 1/m.
    pub s1: f64,
    /// Shape-similarity term S2, 1/m.
    pub s2: f64,
    /// S1 + S2.
    pub score: f64,
}

/// Mean distance from `points` to their projections on `path`, each point first
/// moved by `-shift`.
fn mean_projection_distance(path: &ReferencePath, points: &[Point2], shift: (f64, f64)) -> f64 {
    let mut sweep = path.sweep();
    let mut sum = 0.0;
    for &x in points {
        let y = Point2::new(x.x - shift.0, x.y - shift.1);
        // Points are finite (readers validate them); a failure counts as far away.
        let d = sweep
            .to_frenet(y)
            .and_then(|f| path.to_city(f.s, 0.0))
            .map_or(f64::MAX / 4.0, |foot| foot.distance(y));
        sum += d;
    }
    sum / points.len().max(1) as f64
}

/// Scores one candidate on `points` (oldest first).
pub fn score(path: &ReferencePath, points: &[Point2]) -> (f64, f64) {
    let Some(&last) = points.last() else {
        return (0.0, 0.0);
    };
    let s1 = 1.0 / (mean_projection_distance(path, points, (0.0, 0.0)) + SCORE_EPS_M);
    let foot = path
        .to_frenet(last)
        .and_then(|f| path.to_city(f.s, 0.0))
        .unwrap_or(last);
    let shift = (last.x - foot.x, last.y - foot.y);
    let s2 = 1.0 / (mean_projection_distance(path, points, shift) + SCORE_EPS_M);
    (s1, s2)
}

fn rank_on(candidates: &[CandidatePath], points: &[Point2]) -> Vec<Ranked> {
    let mut ranked: Vec<Ranked> = candidates
        .iter()
        .enumerate()
        .map(|(index, c)| {
            let (s1, s2) = score(&c.path, points);
            Ranked {
                index,
                s1,
                s2,
                score: s1 + s2,
            }
        })
        .collect();
    ranked.sort_by(|a, b| b.score.total_cmp(&a.score).then(a.index.cmp(&b.index)));
    ranked
}

/// Ranks candidates by S1 + S2 on the observed positions, best first.
pub fn rank(candidates: &[CandidatePath], observed: &[Point2]) -> Vec<Ranked> {
    rank_on(candidates, observed)
}

/// **Oracle, for analysis only**: ranks on the whole track, ground-truth future
/// included. Never use it to build samples that are evaluated.
pub fn rank_oracle(candidates: &[CandidatePath], full_track: &[Point2]) -> Vec<Ranked> {
    rank_on(candidates, full_track)
}

/// Half the Argoverse lane polygon width (the API uses 3.8 m lanes), metres.
pub const LANE_HALF_WIDTH_M: f64 = 1.9;

/// The original Argoverse "+map" heuristic (argo-nt): rank candidates by how many
/// observed points fall inside the lane polygons (orthogonal distance to the
/// centerline at most [`LANE_HALF_WIDTH_M`], foot inside the polyline), more first;
/// ties by smaller mean orthogonal distance, then candidate order. In the result,
/// `s1` is the count, `s2` the mean distance (m), and `score` = count − mean/1000.
pub fn rank_in_lane_polygons(candidates: &[CandidatePath], observed: &[Point2]) -> Vec<Ranked> {
    let mut ranked: Vec<Ranked> = candidates
        .iter()
        .enumerate()
        .map(|(index, c)| {
            let (mut inside, mut sum) = (0usize, 0.0);
            for &p in observed {
                if let Ok((s, d)) = c.path.orthogonal_projection(p) {
                    sum += d.abs();
                    if d.abs() <= LANE_HALF_WIDTH_M && s > 0.0 && s < c.path.length_m() {
                        inside += 1;
                    }
                }
            }
            let mean = sum / observed.len().max(1) as f64;
            Ranked {
                index,
                s1: inside as f64,
                s2: mean,
                score: inside as f64 - mean / 1000.0,
            }
        })
        .collect();
    ranked.sort_by(|a, b| b.score.total_cmp(&a.score).then(a.index.cmp(&b.index)));
    ranked
}

/// The candidates tied with the best of `ranked` (best first, as [`rank`]
/// returns it): the best and every candidate after it whose score is at least
/// `best · (1 − TIE_RELATIVE)` ([`TIE_RELATIVE`]), up to the first that is not.
/// Empty only when `ranked` is; more than one entry means a tie.
pub fn tied(ranked: &[Ranked]) -> &[Ranked] {
    let Some((best, rest)) = ranked.split_first() else {
        return ranked;
    };
    let within = rest
        .iter()
        .take_while(|r| r.score >= best.score * (1.0 - TIE_RELATIVE))
        .count();
    &ranked[..=within]
}

/// The candidate reference paths of a scenario and their ranking, best first.
#[derive(Clone, Debug)]
pub struct Selection {
    /// Every candidate path from the lane graph.
    pub candidates: Candidates,
    /// The candidates ranked, best first (empty without a map or a candidate).
    pub ranked: Vec<Ranked>,
}

impl Selection {
    /// The best-ranked candidate, if any.
    pub fn best(&self) -> Option<(&CandidatePath, Ranked)> {
        let r = *self.ranked.first()?;
        Some((&self.candidates.paths[r.index], r))
    }
}

/// The one way every caller (normalization, figures, benchmarks) chooses reference
/// paths: candidates from the scenario's lane graph around the **observed**
/// positions, ranked by `ranking`. Never reads the future.
pub fn select_reference(
    scenario: &Scenario,
    observed: &[Point2],
    ranking: Ranking,
    config: &CandidateConfig,
) -> Selection {
    let step_s = if scenario.step_hz > 0.0 {
        1.0 / scenario.step_hz
    } else {
        0.1
    };
    let horizon_s = scenario.pred_steps as f64 * step_s;
    let candidates = scenario
        .map
        .as_ref()
        .map(|m| candidate_paths(m, observed, step_s, horizon_s, config))
        .unwrap_or_default();
    let ranked = match ranking {
        Ranking::S1S2 | Ranking::S1S2Shared => rank(&candidates.paths, observed),
        Ranking::LanePolygons => rank_in_lane_polygons(&candidates.paths, observed),
    };
    Selection { candidates, ranked }
}
