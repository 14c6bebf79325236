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
//!
//! A polyline that comes back to itself (once around a ring: the search never
//! revisits a lane, but the last ring lane ends where the first began) is cut
//! ahead of the agent, where neither it nor its straight extension passes
//! within [`COME_BACK_M`] of the road [`COME_BACK_GAP_M`] or more behind
//! ([`cut_loop`]). Otherwise a point near the closure has two projections a
//! circumference apart, and a track across it jumps in `s` (see
//! [`crate::diagnose::track_jumps`]).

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

    // Each lane sequence with its polyline, cut where it comes back to itself.
    let mut sequences: Vec<(Vec<usize>, Vec<Point2>)> = Vec::new();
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
        let agent_m: f64 = back.iter().map(|&l| map.lane(l).length_m).sum::<f64>() + s_on_seed;
        back.push(seed);
        // Forwards: depth-first over successors.
        let remaining = forward_m - (lane.length_m - s_on_seed);
        let mut found = Vec::new();
        extend_forward(map, &mut back, remaining, config, &mut found);
        capped_seeds += usize::from(found.len() >= config.max_per_seed);
        sequences.extend(found.into_iter().map(|seq| cut_sequence(map, seq, agent_m)));
    }

    sequences.sort_by(|a, b| a.0.cmp(&b.0));
    sequences.dedup_by(|a, b| a.0 == b.0);
    let keep: Vec<bool> = (0..sequences.len())
        .map(|i| {
            let seq = &sequences[i].0;
            !sequences.iter().enumerate().any(|(j, (other, _))| {
                j != i && other.len() > seq.len() && contains_run(other, seq)
            })
        })
        .collect();
    let mut out = Candidates {
        capped_seeds,
        ..Candidates::default()
    };
    for ((seq, points), keep) in sequences.into_iter().zip(keep) {
        if !keep {
            continue;
        }
        match ReferencePath::new(&points) {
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

/// A path is cut where it comes back within this of itself, metres.
pub const COME_BACK_M: f64 = 3.0;

/// Only parts of the path at least this far behind along it count as coming
/// back, metres: closer parts are the same stretch of road (a chord of any
/// curve with a radius above 2 m spans more than [`COME_BACK_M`] here).
pub const COME_BACK_GAP_M: f64 = 15.0;

/// The polyline of `seq` cut by [`cut_loop`] ahead of `agent_m` (the agent's
/// distance along it, metres), and the lanes it still reaches.
fn cut_sequence(map: &LaneMap, mut seq: Vec<usize>, agent_m: f64) -> (Vec<usize>, Vec<Point2>) {
    let mut points = polyline(map, &seq);
    if let Some(cut_m) = cut_loop(&mut points, agent_m) {
        let mut start_m = 0.0;
        let reached = seq
            .iter()
            .take_while(|&&l| {
                let reached = start_m < cut_m;
                start_m += map.lane(l).length_m;
                reached
            })
            .count();
        seq.truncate(reached.max(1));
    }
    (seq, points)
}

/// How far a path's end is taken to reach along its end direction when its
/// straight extension is checked (what the projection uses beyond the end), metres.
const EXTENSION_M: f64 = 10_000.0;

/// Cuts a polyline that comes back to itself. The closure is its first segment
/// that starts beyond `keep_m` (the agent, along the polyline, metres) and
/// passes within [`COME_BACK_M`] of a segment ending at least
/// [`COME_BACK_GAP_M`] earlier. The polyline ends at the last vertex between
/// the agent and the closure from which its straight extension (what a
/// projection beyond the end uses) also stays that clear of the road behind;
/// at the closure when there is none. Returns the cut polyline's length,
/// metres, when it cut; a polyline that does not come back is left alone.
pub fn cut_loop(points: &mut Vec<Point2>, keep_m: f64) -> Option<f64> {
    // Cheap exit: while every direction stays within ±α of one axis, a chord is
    // at least cos α times its arc; with the headings spread over less than
    // 150° (cos 75° · 15 m = 3.9 m) nothing can come back.
    let mut heading: Option<(f64, f64, f64)> = None; // (current, min, max), radians
    for w in points.windows(2) {
        let (dx, dy) = (w[1].x - w[0].x, w[1].y - w[0].y);
        if dx == 0.0 && dy == 0.0 {
            continue;
        }
        let h = dy.atan2(dx);
        heading = Some(match heading {
            None => (h, h, h),
            Some((c, lo, hi)) => {
                let c = c + (h - c + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI;
                (c, lo.min(c), hi.max(c))
            }
        });
    }
    if heading.is_none_or(|(_, lo, hi)| hi - lo < 150f64.to_radians()) {
        return None;
    }
    let mut arc = Vec::with_capacity(points.len());
    let mut s = 0.0;
    arc.push(s);
    for w in points.windows(2) {
        s += w[0].distance(w[1]);
        arc.push(s);
    }
    // Whether segment `ab`, taken to start at vertex `k`, comes back. Segments
    // that cannot be near `ab` are skipped: a point q of segment j' ≥ j within
    // COME_BACK_M of `ab` has |a − p_j| ≤ |ab| + COME_BACK_M + arc(q) − arc(p_j),
    // since no chord is longer than its arc.
    let comes_back = |k: usize, a: Point2, b: Point2| {
        let limit = arc[k] - COME_BACK_GAP_M;
        let reach = a.distance(b) + COME_BACK_M;
        let mut j = 0;
        while j < k && arc[j + 1] <= limit {
            if segment_distance(points[j], points[j + 1], a, b) < COME_BACK_M {
                return true;
            }
            let slack = a.distance(points[j]) - reach;
            let next = if slack > 0.0 {
                arc[j + 1..].partition_point(|&end| end < arc[j] + slack) + j
            } else {
                j
            };
            j = next.max(j + 1);
        }
        false
    };
    let closure = (1..points.len().saturating_sub(1))
        .find(|&k| arc[k] > keep_m && comes_back(k, points[k], points[k + 1]))?;
    let end = (2..=closure)
        .rev()
        .take_while(|&k| arc[k] > keep_m)
        .find(|&k| {
            let (a, b) = (points[k - 1], points[k]);
            let len = a.distance(b);
            len > 0.0 && {
                let t = EXTENSION_M / len;
                let far = Point2::new(b.x + t * (b.x - a.x), b.y + t * (b.y - a.y));
                !comes_back(k, b, far)
            }
        })
        .unwrap_or(closure);
    points.truncate(end + 1);
    Some(arc[end])
}

/// Distance between segments `p0p1` and `q0q1`, metres (0 where they cross).
fn segment_distance(p0: Point2, p1: Point2, q0: Point2, q1: Point2) -> f64 {
    let cross =
        |o: Point2, a: Point2, b: Point2| (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
    let (d1, d2) = (cross(q0, q1, p0), cross(q0, q1, p1));
    let (d3, d4) = (cross(p0, p1, q0), cross(p0, p1, q1));
    if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
        return 0.0;
    }
    scene::distance_to_segment(p0, q0, q1)
        .min(scene::distance_to_segment(p1, q0, q1))
        .min(scene::distance_to_segment(q0, p0, p1))
        .min(scene::distance_to_segment(q1, p0, p1))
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
