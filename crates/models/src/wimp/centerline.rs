//! WIMP's map input on the host: one heuristic centerline per agent, chosen
//! from the agent's observed steps in the sample's lane graph, and the
//! polyline-attention windows (`WIMP_encoder.py`, `map_features_utils.py`).
//!
//! **Choice** (argoverse-api's heuristic as WIMP's preprocessing runs it, on
//! the lanes the sample holds): the seed lanes pass within 5 m of the agent's
//! last observed position (the radius doubles up to 80 m until one does);
//! from each, lane sequences go back over predecessors and forward over
//! successors; the sequence holding most observed points within a lane's
//! half-width wins, ties to the smaller mean distance, then to the first
//! found (the reference breaks ties at random). Only observed steps decide.
//!
//! **Points.** The winner is resampled every `spacing_m` from `back_m` behind
//! the first observed position, at most `max_points` (the reference keeps the
//! map's own points over 150 m either way; a fixed spacing bounds the window
//! sizes). Without a usable lane (no map, or nothing within 80 m) the
//! centerline is the straight line through the last observed position along
//! the agent's observed motion (the sample's x axis when it hardly moved).

use prep::Sample;
use serde::{Deserialize, Serialize};

/// How centerlines are built.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CenterlineConfig {
    /// Distance between centerline points, metres.
    pub spacing_m: f32,
    /// Most points per centerline.
    pub max_points: usize,
    /// The centerline starts this far behind the first observed position, metres.
    pub back_m: f32,
    /// An observed point this close to a lane's centerline is in the lane, metres.
    pub lane_half_width_m: f32,
}

/// First seed radius, metres (argoverse-api's `_MANHATTAN_THRESHOLD`).
const SEED_RADIUS_M: f32 = 5.0;
/// Largest seed radius, metres.
const MAX_SEED_RADIUS_M: f32 = 80.0;
/// Lane sequences kept per direction and seed lane (bounds the search).
const MAX_BRANCHES: usize = 16;
/// Lanes followed per direction at most.
const MAX_DEPTH: usize = 32;

/// The sample's lanes as polylines, in the sample frame: `[L][points]`.
pub fn lane_polylines(sample: &Sample) -> Vec<Vec<[f32; 2]>> {
    let mut lanes: Vec<Vec<[f32; 2]>> = vec![Vec::new(); sample.lane_attributes.len()];
    for (v, &lane) in sample.lane_vectors.iter().zip(&sample.lane_of_vector) {
        let Some(points) = lanes.get_mut(lane as usize) else {
            continue;
        };
        if points.is_empty() {
            points.push([v[0], v[1]]);
        }
        points.push([v[2], v[3]]);
    }
    lanes
}

fn dist2(a: [f32; 2], b: [f32; 2]) -> f32 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
}

/// Distance from `p` to the polyline and the arc length of its nearest point.
fn project(line: &[[f32; 2]], p: [f32; 2]) -> (f32, f32) {
    let (mut best, mut best_s, mut s0) = (f32::INFINITY, 0.0, 0.0);
    if line.len() == 1 {
        return (dist2(line[0], p).sqrt(), 0.0);
    }
    for w in line.windows(2) {
        let (a, b) = (w[0], w[1]);
        let d = [b[0] - a[0], b[1] - a[1]];
        let len2 = d[0] * d[0] + d[1] * d[1];
        let u = if len2 > 0.0 {
            (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let q = [a[0] + u * d[0], a[1] + u * d[1]];
        let e = dist2(q, p);
        let len = len2.sqrt();
        if e < best {
            best = e;
            best_s = s0 + u * len;
        }
        s0 += len;
    }
    (best.sqrt(), best_s)
}

fn length(line: &[[f32; 2]]) -> f32 {
    line.windows(2).map(|w| dist2(w[0], w[1]).sqrt()).sum()
}

/// Lane sequences from `seed` over `next` (successors or predecessors), each
/// `budget_m` long or ending where the sample's lanes end; `seed` first.
fn sequences(
    seed: usize,
    next: &dyn Fn(usize) -> Vec<usize>,
    lengths: &[f32],
    budget_m: f32,
) -> Vec<Vec<usize>> {
    let mut out = Vec::new();
    let mut stack = vec![(vec![seed], 0.0f32)];
    while let Some((seq, covered)) = stack.pop() {
        let last = seq[seq.len() - 1];
        let options: Vec<usize> = next(last)
            .into_iter()
            .filter(|l| !seq.contains(l))
            .collect();
        if covered >= budget_m || options.is_empty() || seq.len() > MAX_DEPTH {
            out.push(seq);
            if out.len() >= MAX_BRANCHES {
                break;
            }
            continue;
        }
        // Reversed, so the first option is explored first.
        for &l in options.iter().rev() {
            let mut s = seq.clone();
            s.push(l);
            stack.push((s, covered + lengths[l]));
        }
    }
    out
}

/// Concatenates lanes into one polyline (shared end points once).
fn join(lanes: &[Vec<[f32; 2]>], seq: &[usize]) -> Vec<[f32; 2]> {
    let mut line: Vec<[f32; 2]> = Vec::new();
    for &l in seq {
        for &p in &lanes[l] {
            if line.last().is_none_or(|&q| dist2(p, q) > 1e-6) {
                line.push(p);
            }
        }
    }
    line
}

/// Points every `spacing` from arc length `start` along `line`, at most `max`.
fn resample(line: &[[f32; 2]], start: f32, spacing: f32, max: usize) -> Vec<[f32; 2]> {
    let total = length(line);
    let mut out = Vec::with_capacity(max);
    let (mut seg, mut seg_start) = (0usize, 0.0f32);
    let mut s = start.max(0.0);
    while out.len() < max && s <= total + 1e-4 && line.len() >= 2 {
        // Advance to the segment holding `s`.
        loop {
            let len = dist2(line[seg], line[seg + 1]).sqrt();
            if s <= seg_start + len || seg + 2 >= line.len() {
                let u = if len > 0.0 {
                    ((s - seg_start) / len).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let (a, b) = (line[seg], line[seg + 1]);
                out.push([a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])]);
                break;
            }
            seg_start += len;
            seg += 1;
        }
        s += spacing;
    }
    out
}

/// The heuristic centerline of an agent observed at `observed` (in step order,
/// at least one point), in the sample frame; `lanes` from [`lane_polylines`].
pub fn heuristic_centerline(
    sample: &Sample,
    lanes: &[Vec<[f32; 2]>],
    observed: &[[f32; 2]],
    config: &CenterlineConfig,
) -> Vec<[f32; 2]> {
    let (first, last) = (observed[0], observed[observed.len() - 1]);
    let travelled = length(observed);
    let lengths: Vec<f32> = lanes.iter().map(|l| length(l)).collect();
    let usable: Vec<usize> = (0..lanes.len()).filter(|&l| lanes[l].len() >= 2).collect();
    let mut radius = SEED_RADIUS_M;
    let seeds = loop {
        let seeds: Vec<usize> = usable
            .iter()
            .copied()
            .filter(|&l| project(&lanes[l], last).0 <= radius)
            .collect();
        if !seeds.is_empty() || radius >= MAX_SEED_RADIUS_M {
            break seeds;
        }
        radius *= 2.0;
    };
    let attrs = &sample.lane_attributes;
    let valid = |v: &[u32]| -> Vec<usize> {
        v.iter()
            .map(|&x| x as usize)
            .filter(|&x| x < lanes.len() && lanes[x].len() >= 2)
            .collect()
    };
    let successors = |l: usize| valid(&attrs[l].successors);
    let predecessors = |l: usize| valid(&attrs[l].predecessors);
    let front_m = config.spacing_m * config.max_points as f32;
    let back_budget = travelled + config.back_m;
    // (points inside, mean distance) → best; the first found wins ties.
    type Scored = ((usize, f32), Vec<[f32; 2]>);
    let mut best: Option<Scored> = None;
    for &seed in &seeds {
        let past = sequences(seed, &predecessors, &lengths, back_budget);
        let future = sequences(seed, &successors, &lengths, front_m);
        for p in &past {
            for f in &future {
                let seq: Vec<usize> = p.iter().rev().chain(&f[1..]).copied().collect();
                let line = join(lanes, &seq);
                if line.len() < 2 {
                    continue;
                }
                let dists: Vec<f32> = observed.iter().map(|&q| project(&line, q).0).collect();
                let inside = dists
                    .iter()
                    .filter(|&&d| d <= config.lane_half_width_m)
                    .count();
                let mean = dists.iter().sum::<f32>() / dists.len() as f32;
                let better = best.as_ref().is_none_or(|((bi, bm), _)| {
                    inside > *bi || (inside == *bi && mean < *bm - 1e-4)
                });
                if better {
                    best = Some(((inside, mean), line));
                }
            }
        }
    }
    if let Some((_, line)) = best {
        let start = project(&line, first).1 - config.back_m;
        let points = resample(&line, start, config.spacing_m, config.max_points);
        if points.len() >= 2 {
            return points;
        }
    }
    straight(first, last, travelled, config)
}

/// The fallback: a line through `last` along the observed motion.
fn straight(
    first: [f32; 2],
    last: [f32; 2],
    travelled: f32,
    config: &CenterlineConfig,
) -> Vec<[f32; 2]> {
    let d = [last[0] - first[0], last[1] - first[1]];
    let n = d[0].hypot(d[1]);
    let dir = if n >= 0.5 {
        [d[0] / n, d[1] / n]
    } else {
        [1.0, 0.0]
    };
    let back = travelled + config.back_m;
    (0..config.max_points.max(2))
        .map(|i| {
            let s = -back + i as f32 * config.spacing_m;
            [last[0] + s * dir[0], last[1] + s * dir[1]]
        })
        .collect()
}

/// The index of the centerline point nearest `p`.
pub fn closest(line: &[[f32; 2]], p: [f32; 2]) -> usize {
    let mut best = (f32::INFINITY, 0);
    for (i, &q) in line.iter().enumerate() {
        let d = dist2(q, p);
        if d < best.0 {
            best = (d, i);
        }
    }
    best.1
}

/// Polyline-attention windows: for each row, the centerline points from the
/// one nearest the row's position to the one nearest its waypoint (either
/// direction, both included), as flat `(point, row)` pairs, row by row.
pub fn windows(
    lines: &[&[[f32; 2]]],
    positions: &[[f32; 2]],
    waypoints: &[[f32; 2]],
) -> (Vec<u32>, Vec<u32>) {
    let (mut points, mut rows) = (Vec::new(), Vec::new());
    for (r, (line, (&p, &w))) in lines
        .iter()
        .zip(positions.iter().zip(waypoints))
        .enumerate()
    {
        let (a, b) = (closest(line, p), closest(line, w));
        for j in 0..=a.abs_diff(b) {
            points.push((if b >= a { a + j } else { a - j }) as u32);
            rows.push(r as u32);
        }
    }
    (points, rows)
}
