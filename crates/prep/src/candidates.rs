//! Candidate reference paths for the focal agent, from the lane graph and the
//! **observed** positions only.
//!
//! Seeds are the lanes within [`CandidateConfig::seed_radius_m`] of the last
//! observed position (widened up to [`CandidateConfig::max_seed_radius_m`] when
//! none is found), whose direction agrees with the observed motion. Each seed is
//! extended backwards along one predecessor chain (the predecessor nearest to the
//! first observed position) until the observed history is covered, and forwards
//! along every successor branch (depth-first, successors in index order) until
//! `max(min_forward_m, speed × horizon × horizon_factor)` beyond the agent is
//! covered or the graph ends. Sequences are concatenated into polylines;
//! duplicates and sequences contained in others are removed; the rest are sorted
//! by their lane-index sequence. Work is bounded by `max_per_seed` and `max_depth`.

use frenet::{Point2, ReferencePath};
use scene::LaneMap;
use serde::{Deserialize, Serialize};

/// How candidates are searched.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CandidateConfig {
    /// Seed lanes lie within this distance of the last observed position, metres.
    pub seed_radius_m: f64,
    /// The seed radius doubles up to this when no lane is found, metres.
    pub max_seed_radius_m: f64,
    /// Shortest forward extent beyond the agent, metres.
    pub min_forward_m: f64,
    /// Forward extent is at least speed × horizon × this factor.
    pub horizon_factor: f64,
    /// Seed lanes whose direction differs from the observed motion by more than
    /// this are dropped (when the agent moved at least 1 m), degrees.
    pub max_heading_diff_deg: f64,
    /// Most forward branches kept per seed lane.
    pub max_per_seed: usize,
    /// Most lanes added forwards or backwards from a seed.
    pub max_depth: usize,
}

impl Default for CandidateConfig {
    fn default() -> Self {
        Self {
            seed_radius_m: 3.0,
            max_seed_radius_m: 24.0,
            min_forward_m: 100.0,
            horizon_factor: 1.5,
            max_heading_diff_deg: 90.0,
            max_per_seed: 16,
            max_depth: 40,
        }
    }
}

/// One candidate: a sequence of lanes and the reference path along their centerlines.
#[derive(Clone, Debug)]
pub struct CandidatePath {
    /// Lane indices into the map, in driving order.
    pub lanes: Vec<usize>,
    /// The concatenated centerline as a reference path.
    pub path: ReferencePath,
}

/// Candidates and how many sequences could not become a reference path.
#[derive(Clone, Debug, Default)]
pub struct Candidates {
    /// The candidates, in deterministic order.
    pub paths: Vec<CandidatePath>,
    /// Lane sequences dropped because their polyline is degenerate (e.g. turns back on itself).
    pub rejected: usize,
    /// Seed lanes whose forward search stopped at `max_per_seed` branches: the
    /// hard bound was hit, so some branches may be missing.
    pub capped_seeds: usize,
}

/// Heading of the observed motion (radians) if the agent moved at least `min_m` metres.
pub(crate) fn motion_heading(observed: &[Point2], min_m: f64) -> Option<f64> {
    let last = *observed.last()?;
    observed
        .iter()
        .rev()
        .find(|p| p.distance(last) >= min_m)
        .map(|p| (last.y - p.y).atan2(last.x - p.x))
}

fn observed_length(observed: &[Point2]) -> f64 {
    observed.windows(2).map(|w| w[0].distance(w[1])).sum()
}

/// Arc length along `line` of the point nearest to `p`, and the direction (radians)
/// of the segment it lies on.
fn nearest_on(line: &[Point2], p: Point2) -> (f64, f64) {
    let mut best = (f64::INFINITY, 0.0, 0.0);
    let mut s0 = 0.0;
    for w in line.windows(2) {
        let (ex, ey) = (w[1].x - w[0].x, w[1].y - w[0].y);
        let len = ex.hypot(ey);
        if len > 0.0 {
            let t = (((p.x - w[0].x) * ex + (p.y - w[0].y) * ey) / (len * len)).clamp(0.0, 1.0);
            let q = Point2::new(w[0].x + t * ex, w[0].y + t * ey);
            let d = q.distance(p);
            if d < best.0 {
                best = (d, s0 + t * len, ey.atan2(ex));
            }
        }
        s0 += len;
    }
    (best.1, best.2)
}

fn angle_diff(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::TAU);
    d.min(std::f64::consts::TAU - d)
}

/// Finds the candidate reference paths for an agent observed at `observed`
/// (city frame, oldest first), sampled every `step_s` seconds, to be predicted
/// `horizon_s` seconds ahead.
pub fn candidate_paths(
    map: &LaneMap,
    observed: &[Point2],
    step_s: f64,
    horizon_s: f64,
    config: &CandidateConfig,
) -> Candidates {
    let (Some(&first), Some(&last)) = (observed.first(), observed.last()) else {
        return Candidates::default();
    };
    let heading = motion_heading(observed, 1.0);
    let duration_s = step_s * observed.len().saturating_sub(1) as f64;
    let speed_mps = if duration_s > 0.0 {
        first.distance(last) / duration_s
    } else {
        0.0
    };
    let forward_m = config
        .min_forward_m
        .max(speed_mps * horizon_s * config.horizon_factor);
    let backward_m = observed_length(observed) + 10.0;

    // Seeds: nearest lanes first, widening the radius until something is found.
    let mut radius = config.seed_radius_m.max(0.1);
    let seeds: Vec<usize> = loop {
        let near = map.lanes_within(last, radius);
        let aligned: Vec<usize> = near
            .iter()
            .filter(|&&(i, _)| {
                heading.is_none_or(|h| {
                    let (_, dir) = nearest_on(&map.lane(i).centerline, last);
                    angle_diff(dir, h) <= config.max_heading_diff_deg.to_radians()
                })
            })
            .map(|&(i, _)| i)
            .collect();
        let found = if aligned.is_empty() {
            near.iter().map(|&(i, _)| i).collect()
        } else {
            aligned
        };
        if !found.is_empty() || radius >= config.max_seed_radius_m {
            break found;
        }
        radius = (radius * 2.0).min(config.max_seed_radius_m);
    };

    let mut sequences: Vec<Vec<usize>> = Vec::new();
    let mut capped_seeds = 0;
    for &seed in &seeds {
        let lane = map.lane(seed);
        let (s_on_seed, _) = nearest_on(&lane.centerline, last);
        // Backwards: one chain, the predecessor nearest to the first observed point.
        let mut back = Vec::new();
        let mut covered = s_on_seed;
        let mut current = seed;
        while covered < backward_m && back.len() < config.max_depth {
            let best = map
                .lane(current)
                .predecessors
                .iter()
                .copied()
                .filter(|p| *p != seed && !back.contains(p))
                .map(|p| (map.distance_to_lane(p, first), p))
                .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            let Some((_, p)) = best else { break };
            back.push(p);
            covered += map.lane(p).length_m;
            current = p;
        }
        back.reverse();
        back.push(seed);
        // Forwards: depth-first over successors.
        let remaining = forward_m - (lane.length_m - s_on_seed);
        let mut found = Vec::new();
        extend_forward(map, &mut back, remaining, config, &mut found);
        capped_seeds += usize::from(found.len() >= config.max_per_seed);
        sequences.extend(found);
    }

    sequences.sort();
    sequences.dedup();
    let keep: Vec<bool> = (0..sequences.len())
        .map(|i| {
            !sequences.iter().enumerate().any(|(j, other)| {
                j != i && other.len() > sequences[i].len() && contains_run(other, &sequences[i])
            })
        })
        .collect();
    let mut out = Candidates {
        capped_seeds,
        ..Candidates::default()
    };
    for (seq, keep) in sequences.into_iter().zip(keep) {
        if !keep {
            continue;
        }
        match ReferencePath::new(&polyline(map, &seq)) {
            Ok(path) => out.paths.push(CandidatePath { lanes: seq, path }),
            Err(_) => out.rejected += 1,
        }
    }
    out
}

fn extend_forward(
    map: &LaneMap,
    seq: &mut Vec<usize>,
    remaining: f64,
    config: &CandidateConfig,
    out: &mut Vec<Vec<usize>>,
) {
    if out.len() >= config.max_per_seed {
        return;
    }
    let last = seq[seq.len() - 1];
    let successors: Vec<usize> = map
        .lane(last)
        .successors
        .iter()
        .copied()
        .filter(|s| !seq.contains(s))
        .collect();
    if remaining <= 0.0 || successors.is_empty() || seq.len() >= config.max_depth {
        out.push(seq.clone());
        return;
    }
    for s in successors {
        seq.push(s);
        extend_forward(map, seq, remaining - map.lane(s).length_m, config, out);
        seq.pop();
        if out.len() >= config.max_per_seed {
            return;
        }
    }
}

/// Whether `run` occurs as a contiguous run inside `seq`.
fn contains_run(seq: &[usize], run: &[usize]) -> bool {
    run.is_empty() || seq.windows(run.len()).any(|w| w == run)
}

/// Joint points closer than this to the previous lane's end are dropped, metres.
const JOINT_MERGE_M: f64 = 0.5;

/// The concatenated centerline of a lane sequence.
pub fn polyline(map: &LaneMap, lanes: &[usize]) -> Vec<Point2> {
    let mut out: Vec<Point2> = Vec::new();
    for &i in lanes {
        let line = &map.lane(i).centerline;
        let joint = out
            .last()
            .is_some_and(|q| line.first().is_some_and(|p| q.distance(*p) < JOINT_MERGE_M));
        out.extend_from_slice(&line[usize::from(joint)..]);
    }
    out
}
