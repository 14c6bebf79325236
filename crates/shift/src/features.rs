//! 21 road-geometry features per scenario, from the lane map around the focal
//! agent's **last observed** position, in the agent frame (origin there, x along
//! the observed heading), so they are invariant to moving the whole scene.
//!
//! "Nearby lanes" are the lanes whose centerline passes within
//! [`NEARBY_RADIUS_M`] of the agent. The "agent path" starts on the nearby lane
//! nearest to the agent among those aligned with its heading (within 90°) and
//! follows first successors for [`FORWARD_M`] ahead and first predecessors for
//! [`BACKWARD_M`] behind. Every feature is finite: a missing quantity takes the
//! documented default.

use frenet::Point2;
use scene::{LaneMap, Scenario, TurnDirection};
use serde::Serialize;

/// Radius of the nearby-lane query, metres.
pub const NEARBY_RADIUS_M: f64 = 30.0;
/// Length of the agent path ahead, metres.
pub const FORWARD_M: f64 = 50.0;
/// Length of the agent path behind, metres.
pub const BACKWARD_M: f64 = 30.0;
/// Lane width used when no boundary or neighbour gives one (the Argoverse API's value), metres.
pub const DEFAULT_LANE_WIDTH_M: f64 = 3.8;
/// Number of features.
pub const FEATURE_COUNT: usize = 21;

/// Name, unit and definition of one feature.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct FeatureDef {
    /// Short name.
    pub name: &'static str,
    /// Unit.
    pub unit: &'static str,
    /// Formula.
    pub definition: &'static str,
}

/// The 21 features, in vector order.
pub const FEATURES: [FeatureDef; FEATURE_COUNT] = [
    FeatureDef {
        name: "lane_count",
        unit: "lanes",
        definition: "number of nearby lanes",
    },
    FeatureDef {
        name: "intersection_share",
        unit: "1",
        definition: "share of nearby lanes with is_intersection",
    },
    FeatureDef {
        name: "turn_share",
        unit: "1",
        definition: "share of nearby lanes with turn_direction LEFT or RIGHT",
    },
    FeatureDef {
        name: "traffic_control_share",
        unit: "1",
        definition: "share of nearby lanes with has_traffic_control",
    },
    FeatureDef {
        name: "mean_abs_deflection",
        unit: "deg",
        definition: "mean over nearby lanes of |heading(last segment) - heading(first segment)|",
    },
    FeatureDef {
        name: "max_abs_deflection",
        unit: "deg",
        definition: "largest such deflection among nearby lanes",
    },
    FeatureDef {
        name: "mean_curvature",
        unit: "1/m",
        definition: "mean over nearby lanes of their mean |turn angle| / segment length",
    },
    FeatureDef {
        name: "max_curvature",
        unit: "1/m",
        definition: "largest |turn angle| / segment length over nearby lanes",
    },
    FeatureDef {
        name: "curvature_std",
        unit: "1/m",
        definition: "standard deviation of the per-vertex curvature over nearby lanes",
    },
    FeatureDef {
        name: "successors_mean",
        unit: "lanes",
        definition: "mean successor count of nearby lanes",
    },
    FeatureDef {
        name: "predecessors_mean",
        unit: "lanes",
        definition: "mean predecessor count of nearby lanes",
    },
    FeatureDef {
        name: "branch_share",
        unit: "1",
        definition: "share of nearby lanes with at least 2 successors",
    },
    FeatureDef {
        name: "merge_share",
        unit: "1",
        definition: "share of nearby lanes with at least 2 predecessors",
    },
    FeatureDef {
        name: "neighbour_share",
        unit: "1",
        definition: "share of nearby lanes with a left or right neighbour",
    },
    FeatureDef {
        name: "path_deflection",
        unit: "deg",
        definition: "signed heading change of the agent path over 50 m ahead (left positive)",
    },
    FeatureDef {
        name: "path_turning",
        unit: "deg",
        definition: "total absolute turning of the agent path over 50 m ahead",
    },
    FeatureDef {
        name: "path_end_x",
        unit: "m",
        definition: "agent-frame x of the agent path's point 50 m ahead (0 without a path)",
    },
    FeatureDef {
        name: "path_end_y",
        unit: "m",
        definition: "agent-frame y of that point (0 without a path)",
    },
    FeatureDef {
        name: "path_start_y",
        unit: "m",
        definition: "agent-frame y of the agent path's point 30 m behind (0 without a path)",
    },
    FeatureDef {
        name: "lane_width",
        unit: "m",
        definition: "agent lane width: mean boundary distance, else distance to its neighbour, else 3.8",
    },
    FeatureDef {
        name: "heading_spread",
        unit: "deg",
        definition: "circular standard deviation of nearby lane directions at their nearest point",
    },
];

fn heading(a: Point2, b: Point2) -> f64 {
    (b.y - a.y).atan2(b.x - a.x)
}

/// Nearest point on a polyline to `p`: (distance, direction of that segment).
fn nearest(line: &[Point2], p: Point2) -> (f64, f64) {
    let mut best = (f64::INFINITY, 0.0);
    for w in line.windows(2) {
        let (ex, ey) = (w[1].x - w[0].x, w[1].y - w[0].y);
        let len2 = ex * ex + ey * ey;
        if len2 <= 0.0 {
            continue;
        }
        let t = (((p.x - w[0].x) * ex + (p.y - w[0].y) * ey) / len2).clamp(0.0, 1.0);
        let d = p.distance(Point2::new(w[0].x + t * ex, w[0].y + t * ey));
        if d < best.0 {
            best = (d, ey.atan2(ex));
        }
    }
    best
}

/// Per-vertex curvatures (|turn| / mean adjacent segment length) of a polyline.
fn curvatures(line: &[Point2]) -> impl Iterator<Item = f64> + '_ {
    line.windows(3).map(|w| {
        let turn = frenet::wrap_angle(heading(w[1], w[2]) - heading(w[0], w[1])).abs();
        turn / (0.5 * (w[0].distance(w[1]) + w[1].distance(w[2]))).max(1e-6)
    })
}

/// Walks `length_m` along first successors (`forward`) or first predecessors from
/// the point of `lane` nearest to `p`; returns the walked points in driving order.
fn walk(map: &LaneMap, lane: usize, p: Point2, length_m: f64, forward: bool) -> Vec<Point2> {
    let line = &map.lane(lane).centerline;
    // Index of the vertex after / before the nearest point.
    let mut k = 0;
    let mut best = f64::INFINITY;
    for (i, q) in line.iter().enumerate() {
        let d = q.distance(p);
        if d < best {
            best = d;
            k = i;
        }
    }
    let mut out = vec![p];
    let mut acc = 0.0;
    let mut current = lane;
    let mut pts: Vec<Point2> = if forward {
        line[k..].to_vec()
    } else {
        line[..=k].iter().rev().copied().collect()
    };
    let mut visited = vec![lane];
    loop {
        for q in pts {
            let last = out[out.len() - 1];
            acc += last.distance(q);
            out.push(q);
            if acc >= length_m {
                if !forward {
                    out.reverse();
                }
                return out;
            }
        }
        let next = if forward {
            map.lane(current).successors.first()
        } else {
            map.lane(current).predecessors.first()
        };
        match next {
            Some(&n) if !visited.contains(&n) => {
                visited.push(n);
                current = n;
                let c = &map.lane(n).centerline;
                pts = if forward {
                    c[1..].to_vec()
                } else {
                    c[..c.len() - 1].iter().rev().copied().collect()
                };
            }
            _ => {
                if !forward {
                    out.reverse();
                }
                return out;
            }
        }
    }
}

/// The 21 features of a scenario; without a map (or an observed focal position)
/// every feature is 0.
pub fn features(scenario: &Scenario) -> [f64; FEATURE_COUNT] {
    let focal = scenario.focal_track();
    let obs = scenario.obs_steps.min(scenario.steps());
    let observed: Vec<Point2> = (0..obs).filter_map(|t| focal.position(t)).collect();
    let (Some(map), Some(&p)) = (scenario.map.as_ref(), observed.last()) else {
        return [0.0; FEATURE_COUNT];
    };
    let h = observed
        .iter()
        .rev()
        .find(|q| q.distance(p) >= 1.0)
        .map(|q| heading(*q, p))
        .or_else(|| {
            focal
                .states
                .get(obs.saturating_sub(1))
                .copied()
                .flatten()
                .and_then(|s| s.heading_rad)
        })
        .unwrap_or(0.0);
    road_features(map, p, h)
}

/// The 21 features of the road around position `p` (city frame) for an agent heading `h` (radians).
pub fn road_features(map: &LaneMap, p: Point2, h: f64) -> [f64; FEATURE_COUNT] {
    let mut f = [0.0; FEATURE_COUNT];
    let near = map.lanes_within(p, NEARBY_RADIUS_M);
    let n = near.len();
    f[0] = n as f64;
    if n > 0 {
        let share = |pred: &dyn Fn(&scene::Lane) -> bool| {
            near.iter().filter(|&&(i, _)| pred(map.lane(i))).count() as f64 / n as f64
        };
        f[1] = share(&|l| l.is_intersection);
        f[2] = share(&|l| l.turn_direction != TurnDirection::None);
        f[3] = share(&|l| l.has_traffic_control);
        let deflections: Vec<f64> = near
            .iter()
            .map(|&(i, _)| {
                let c = &map.lane(i).centerline;
                frenet::wrap_angle(heading(c[c.len() - 2], c[c.len() - 1]) - heading(c[0], c[1]))
                    .abs()
                    .to_degrees()
            })
            .collect();
        f[4] = deflections.iter().sum::<f64>() / n as f64;
        f[5] = deflections.iter().copied().fold(0.0, f64::max);
        let mut all_k = Vec::new();
        let mut mean_k = 0.0;
        for &(i, _) in &near {
            let ks: Vec<f64> = curvatures(&map.lane(i).centerline).collect();
            if !ks.is_empty() {
                mean_k += ks.iter().sum::<f64>() / ks.len() as f64;
            }
            all_k.extend(ks);
        }
        f[6] = mean_k / n as f64;
        f[7] = all_k.iter().copied().fold(0.0, f64::max);
        if !all_k.is_empty() {
            let m = all_k.iter().sum::<f64>() / all_k.len() as f64;
            f[8] =
                (all_k.iter().map(|k| (k - m) * (k - m)).sum::<f64>() / all_k.len() as f64).sqrt();
        }
        f[9] = near
            .iter()
            .map(|&(i, _)| map.lane(i).successors.len() as f64)
            .sum::<f64>()
            / n as f64;
        f[10] = near
            .iter()
            .map(|&(i, _)| map.lane(i).predecessors.len() as f64)
            .sum::<f64>()
            / n as f64;
        f[11] = share(&|l| l.successors.len() >= 2);
        f[12] = share(&|l| l.predecessors.len() >= 2);
        f[13] = share(&|l| l.left_neighbor.is_some() || l.right_neighbor.is_some());
        // Circular spread of lane directions relative to the agent heading.
        let (mut cs, mut sn) = (0.0, 0.0);
        for &(i, _) in &near {
            let (_, dir) = nearest(&map.lane(i).centerline, p);
            cs += (dir - h).cos();
            sn += (dir - h).sin();
        }
        let r = (cs.hypot(sn) / n as f64).clamp(1e-12, 1.0);
        f[20] = (-2.0 * r.ln()).sqrt().to_degrees();
    }
    // The agent's lane: nearest aligned nearby lane.
    let agent_lane = near
        .iter()
        .find(|&&(i, _)| {
            frenet::wrap_angle(nearest(&map.lane(i).centerline, p).1 - h).abs()
                <= std::f64::consts::FRAC_PI_2
        })
        .or(near.first())
        .map(|&(i, _)| i);
    f[19] = DEFAULT_LANE_WIDTH_M;
    if let Some(lane) = agent_lane {
        let (c, s) = (h.cos(), h.sin());
        let local = |q: Point2| {
            (
                (q.x - p.x) * c + (q.y - p.y) * s,
                -(q.x - p.x) * s + (q.y - p.y) * c,
            )
        };
        let ahead = walk(map, lane, p, FORWARD_M, true);
        if ahead.len() >= 3 {
            let hs: Vec<f64> = ahead
                .windows(2)
                .filter(|w| w[0].distance(w[1]) > 1e-6)
                .map(|w| heading(w[0], w[1]))
                .collect();
            let turns: Vec<f64> = hs
                .windows(2)
                .map(|w| frenet::wrap_angle(w[1] - w[0]))
                .collect();
            f[14] = turns.iter().sum::<f64>().to_degrees();
            f[15] = turns.iter().map(|t| t.abs()).sum::<f64>().to_degrees();
        }
        if let Some(&end) = ahead.last() {
            (f[16], f[17]) = local(end);
        }
        let behind = walk(map, lane, p, BACKWARD_M, false);
        if let Some(&start) = behind.first() {
            f[18] = local(start).1;
        }
        let l = map.lane(lane);
        f[19] = match (&l.left_boundary, &l.right_boundary) {
            (Some(a), Some(b)) if !a.is_empty() && !b.is_empty() => {
                let ws: Vec<f64> = a
                    .iter()
                    .map(|q| nearest(b, *q).0)
                    .filter(|d| d.is_finite())
                    .collect();
                if ws.is_empty() {
                    DEFAULT_LANE_WIDTH_M
                } else {
                    ws.iter().sum::<f64>() / ws.len() as f64
                }
            }
            _ => l
                .left_neighbor
                .or(l.right_neighbor)
                .map_or(DEFAULT_LANE_WIDTH_M, |nb| {
                    let mid = l.centerline[l.centerline.len() / 2];
                    nearest(&map.lane(nb).centerline, mid).0.min(10.0)
                }),
        };
    }
    for v in &mut f {
        if !v.is_finite() {
            *v = 0.0;
        }
    }
    f
}
