//! Road users other than moving vehicles, added on top of a vehicle simulation
//! ([`crate::traffic::simulate`]): pedestrians on sidewalks and crosswalks at
//! junctions, cyclists at the road edge, parked vehicles on the shoulder.
//!
//! Vehicles do not react to them; they are placed where vehicles never are:
//! - **sidewalks** run [`SIDEWALK_OFFSET_M`] outside the edge of every outermost
//!   lane; **crosswalks** cross each junction arm at its junction end, and a
//!   pedestrian steps onto one only when no vehicle comes within
//!   [`CROSSWALK_CLEARANCE_M`] of it while crossing (gap acceptance against the
//!   recorded vehicles);
//! - **cyclists** ride [`CYCLIST_EDGE_M`] inside the right edge of the outermost
//!   lane, where a vehicle keeping its lane (or changing lanes) never is, and
//!   follow each other;
//! - **parked vehicles** stand on the shoulder, [`SHOULDER_OFFSET_M`] outside
//!   the lane edge, nose to tail.
//!
//! All of them appear in the scenarios as `OTHERS` (Argoverse 1 has no other
//! object type), so the map-only baselines ignore them and the neural models see them.

use common::SplitMix64;
use frenet::Point2;
use serde::{Deserialize, Serialize};

use crate::Family;
use crate::road::{Network, offset};
use crate::traffic::{Recording, STEP_S, at, geom};

/// Distance of a sidewalk's centre line outside the lane edge, metres.
pub const SIDEWALK_OFFSET_M: f64 = 3.0;
/// Distance of a parked vehicle's centre outside the lane edge, metres.
pub const SHOULDER_OFFSET_M: f64 = 1.25;
/// Distance of a cyclist's centre inside the right lane edge, metres.
pub const CYCLIST_EDGE_M: f64 = 0.4;
/// Cyclist length and width, metres.
pub const CYCLIST_SIZE_M: (f64, f64) = (1.8, 0.6);
/// Pedestrian footprint (a square of this side), metres.
pub const PEDESTRIAN_SIZE_M: f64 = 0.6;
/// A crossing starts only if no vehicle centre will come this close to the
/// pedestrian while crossing, metres (half a vehicle's diagonal, half a
/// pedestrian's, and 0.9 m).
pub const CROSSWALK_CLEARANCE_M: f64 = 3.8;
/// A pedestrian waiting longer than this at a crosswalk gives up, seconds.
const MAX_WAIT_S: f64 = 40.0;

/// What kind of road user a track is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum UserKind {
    /// On a sidewalk or a crosswalk.
    Pedestrian,
    /// At the road edge.
    Cyclist,
    /// Standing on the shoulder.
    Parked,
}

/// One road user's recorded poses: per simulated step, (centre, heading in radians).
#[derive(Clone, Debug)]
pub struct UserTrack {
    /// Its kind.
    pub kind: UserKind,
    /// `poses[step]`, `None` while it is not there.
    pub poses: Vec<Option<(Point2, f64)>>,
}

/// How many other road users there are and how they move.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RoadUsers {
    /// Pedestrians appearing per minute at each crosswalk of a junction network.
    pub pedestrians_per_min: f64,
    /// Share of them that cross (the others walk along the sidewalk or stand).
    pub pedestrian_cross_share: f64,
    /// Share of the non-crossing pedestrians that stand still.
    pub pedestrian_standing_share: f64,
    /// Walking speed range, m/s.
    pub pedestrian_speed_mps: (f64, f64),
    /// Cyclists appearing per minute at each outermost entry lane of a road network
    /// (straight, curved, S-bend).
    pub cyclists_per_min: f64,
    /// Riding speed range, m/s.
    pub cyclist_speed_mps: (f64, f64),
    /// Share of road networks (straight, gentle/sharp curve, S-bend) with parked vehicles.
    pub parked_share: f64,
    /// Length of a row of parked vehicles along one road edge, metres.
    pub parked_row_m: (f64, f64),
    /// Centre-to-centre spacing in a row, metres.
    pub parked_spacing_m: (f64, f64),
}

impl RoadUsers {
    /// None at all (the clean benchmark).
    pub fn none() -> Self {
        Self {
            pedestrians_per_min: 0.0,
            cyclists_per_min: 0.0,
            parked_share: 0.0,
            ..Self::default()
        }
    }
}

impl Default for RoadUsers {
    fn default() -> Self {
        Self {
            pedestrians_per_min: 3.0,
            pedestrian_cross_share: 0.6,
            pedestrian_standing_share: 0.3,
            pedestrian_speed_mps: (0.9, 1.6),
            cyclists_per_min: 1.0,
            cyclist_speed_mps: (3.0, 6.5),
            parked_share: 0.6,
            parked_row_m: (30.0, 120.0),
            parked_spacing_m: (6.0, 11.0),
        }
    }
}

/// A polyline with its arc length.
struct Path {
    points: Vec<Point2>,
    geom: crate::traffic::LaneGeom,
}

impl Path {
    fn new(points: Vec<Point2>) -> Self {
        let geom = geom(&points);
        Self { points, geom }
    }
    fn length(&self) -> f64 {
        self.geom.length
    }
    fn at(&self, s: f64) -> (Point2, f64) {
        at(&self.points, &self.geom, s)
    }
}

/// Chains of outermost (rightmost), non-junction lanes, in driving order.
fn edge_chains(net: &Network) -> Vec<Vec<usize>> {
    let edge = |l: usize| net.lanes[l].right.is_none() && !net.lanes[l].is_intersection;
    let next = |l: usize| net.lanes[l].successors.iter().copied().find(|&s| edge(s));
    let mut chains = Vec::new();
    for l in (0..net.lanes.len()).filter(|&l| edge(l)) {
        if net.lanes[l].predecessors.iter().any(|&p| edge(p)) {
            continue;
        }
        let mut chain = vec![l];
        while let Some(n) = next(chain[chain.len() - 1]) {
            if chain.contains(&n) {
                break;
            }
            chain.push(n);
        }
        chains.push(chain);
    }
    chains
}

fn chain_points(net: &Network, chain: &[usize]) -> Vec<Point2> {
    let mut pts: Vec<Point2> = Vec::new();
    for &l in chain {
        for &p in &net.lanes[l].points {
            if pts.last().is_none_or(|q: &Point2| q.distance(p) > 1e-6) {
                pts.push(p);
            }
        }
    }
    pts
}

/// Distance from `p` to a polyline.
fn distance_to(points: &[Point2], p: Point2) -> f64 {
    points
        .windows(2)
        .map(|w| segment_distance(w[0], w[1], p))
        .fold(f64::INFINITY, f64::min)
}

fn segment_distance(a: Point2, b: Point2, p: Point2) -> f64 {
    let (ex, ey) = (b.x - a.x, b.y - a.y);
    let t =
        (((p.x - a.x) * ex + (p.y - a.y) * ey) / (ex * ex + ey * ey).max(1e-12)).clamp(0.0, 1.0);
    p.distance(Point2::new(a.x + t * ex, a.y + t * ey))
}

/// A crosswalk across a junction arm, from the sidewalk beside its approach
/// chain (`near`) to the sidewalk beside its exit chain (`far`, if there is one).
struct Crosswalk {
    from: Point2,
    to: Point2,
    /// Sidewalk of the approach chain, ending at `from`.
    near: Path,
    /// Sidewalk of the exit chain, starting at `to`.
    far: Option<Path>,
}

fn crosswalks(net: &Network, chains: &[Vec<usize>]) -> Vec<Crosswalk> {
    let w = net.lane_width_m;
    let side = w / 2.0 + SIDEWALK_OFFSET_M;
    let sidewalk = |chain: &[usize]| offset(&chain_points(net, chain), -side);
    let mut out = Vec::new();
    for chain in chains {
        let last = chain[chain.len() - 1];
        if !net.lanes[last]
            .successors
            .iter()
            .any(|&s| net.lanes[s].is_intersection)
        {
            continue;
        }
        let pts = &net.lanes[last].points;
        let (a, e) = (pts[pts.len() - 2], pts[pts.len() - 1]);
        let h = (e.y - a.y).atan2(e.x - a.x);
        let (tx, ty) = (h.cos(), h.sin());
        let n = (-ty, tx);
        // Half a metre back from the stop line, scan to the left across the arm.
        let base = Point2::new(
            e.x - 0.5 * tx - n.0 * w / 2.0,
            e.y - 0.5 * ty - n.1 * w / 2.0,
        );
        // Lanes of the arm near here (the scan reaches at most 40 m).
        let road: Vec<&[Point2]> = net
            .lanes
            .iter()
            .filter(|l| !l.is_intersection && l.points.iter().any(|p| p.distance(base) < 45.0))
            .map(|l| l.points.as_slice())
            .collect();
        let mut width: f64 = 0.0;
        let mut t = 0.0;
        while t < 40.0 {
            let p = Point2::new(base.x + n.0 * t, base.y + n.1 * t);
            if road.iter().any(|l| distance_to(l, p) <= w / 2.0 + 0.05) {
                width = t;
            } else if t > width + 1.0 {
                break;
            }
            t += 0.25;
        }
        let from = Point2::new(
            base.x - n.0 * SIDEWALK_OFFSET_M,
            base.y - n.1 * SIDEWALK_OFFSET_M,
        );
        let reach = width + SIDEWALK_OFFSET_M;
        let to = Point2::new(base.x + n.0 * reach, base.y + n.1 * reach);
        // The exit chain whose sidewalk starts next to `to`.
        let far = chains
            .iter()
            .filter(|c| {
                net.lanes[c[0]]
                    .predecessors
                    .iter()
                    .any(|&p| net.lanes[p].is_intersection)
            })
            .map(|c| sidewalk(c))
            .filter(|s| s[0].distance(to) < 3.0)
            .min_by(|x, y| x[0].distance(to).total_cmp(&y[0].distance(to)))
            .map(Path::new);
        out.push(Crosswalk {
            from,
            to,
            near: Path::new(sidewalk(chain)),
            far,
        });
    }
    out
}

/// Per simulated step, the centres of the vehicles within
/// [`CROSSWALK_CLEARANCE_M`] of segment `a`–`b` (the only ones a pedestrian on
/// it can meet).
fn vehicles_near(rec: &Recording, a: Point2, b: Point2) -> Vec<Vec<Point2>> {
    (0..rec.steps)
        .map(|k| {
            rec.tracks
                .iter()
                .filter_map(|t| t[k].map(|p| p.position))
                .filter(|&p| segment_distance(a, b, p) < CROSSWALK_CLEARANCE_M)
                .collect()
        })
        .collect()
}

/// Poisson arrival steps over `steps` at `per_min`.
fn arrivals(rng: &mut SplitMix64, per_min: f64, steps: usize) -> Vec<usize> {
    let p = per_min / 60.0 * STEP_S;
    if p <= 0.0 {
        return Vec::new();
    }
    (0..steps).filter(|_| rng.unit() < p).collect()
}

fn pedestrians(
    net: &Network,
    rec: &Recording,
    cfg: &RoadUsers,
    chains: &[Vec<usize>],
    rng: &mut SplitMix64,
) -> Vec<UserTrack> {
    let mut out = Vec::new();
    for cw in crosswalks(net, chains) {
        let near = vehicles_near(rec, cw.from, cw.to);
        for k0 in arrivals(rng, cfg.pedestrians_per_min, rec.steps) {
            let v = rng.uniform(cfg.pedestrian_speed_mps.0, cfg.pedestrian_speed_mps.1);
            let mut poses = vec![None; rec.steps];
            if rng.unit() < cfg.pedestrian_cross_share {
                // Near sidewalk -> crosswalk -> far sidewalk, or the reverse.
                let near_len = rng.uniform(3.0, 50.0).min(cw.near.length());
                let far_len = cw
                    .far
                    .as_ref()
                    .map_or(0.0, |f| rng.uniform(5.0, 50.0).min(f.length()));
                let mut route: Vec<Point2> = Vec::new();
                let n = (near_len / 1.0).ceil().max(1.0) as usize;
                for i in 0..=n {
                    let s = cw.near.length() - near_len + near_len * i as f64 / n as f64;
                    route.push(cw.near.at(s).0);
                }
                let c0 = route.len();
                route.push(cw.from);
                route.push(cw.to);
                if let Some(far) = &cw.far {
                    let m = (far_len / 1.0).ceil().max(1.0) as usize;
                    for i in 0..=m {
                        route.push(far.at(far_len * i as f64 / m as f64).0);
                    }
                }
                let mut cross = (c0, c0 + 1);
                if rng.unit() < 0.5 {
                    route.reverse();
                    cross = (route.len() - 1 - cross.1, route.len() - 1 - cross.0);
                }
                walk_route(&near, &route, cross, v, k0, &mut poses);
            } else {
                let path = if rng.unit() < 0.5 {
                    &cw.near
                } else {
                    cw.far.as_ref().unwrap_or(&cw.near)
                };
                let s0 = rng.uniform(0.0, path.length());
                let standing = rng.unit() < cfg.pedestrian_standing_share;
                let dir = if rng.unit() < 0.5 { 1.0 } else { -1.0 };
                let facing = if dir > 0.0 { 0.0 } else { std::f64::consts::PI };
                let stay = rng.range(100, 600);
                let mut s = s0;
                for (k, slot) in poses.iter_mut().enumerate().skip(k0) {
                    if s < 0.0 || s > path.length() || (standing && k > k0 + stay) {
                        break;
                    }
                    let (p, h) = path.at(s);
                    *slot = Some((p, h + facing));
                    if !standing {
                        s += dir * v * STEP_S;
                    }
                }
            }
            if poses.iter().any(Option::is_some) {
                out.push(UserTrack {
                    kind: UserKind::Pedestrian,
                    poses,
                });
            }
        }
    }
    out
}

/// Walks `route` from step `k0` at `v`, waiting before the segment `cross`
/// (indices of its two points) until it can cross without meeting a vehicle
/// (`near`: see [`vehicles_near`]).
fn walk_route(
    near: &[Vec<Point2>],
    route: &[Point2],
    cross: (usize, usize),
    v: f64,
    k0: usize,
    poses: &mut [Option<(Point2, f64)>],
) {
    let path = Path::new(route.to_vec());
    let (s_cross, s_end) = (path.geom.s[cross.0], path.geom.s[cross.1]);
    let steps = near.len();
    // Whether walking on from arc length `s` at step `k` meets no vehicle until
    // the far curb (plus a step).
    let clear = |k: usize, s: f64| {
        let mut j = 0;
        loop {
            let sj = s + v * STEP_S * j as f64;
            if sj > s_end + v * STEP_S || k + j >= steps {
                return true;
            }
            let q = path.at(sj).0;
            if near[k + j]
                .iter()
                .any(|c| c.distance(q) < CROSSWALK_CLEARANCE_M)
            {
                return false;
            }
            j += 1;
        }
    };
    let mut s = 0.0;
    let mut cleared = false;
    let mut waited = 0usize;
    for (k, slot) in poses.iter_mut().enumerate().skip(k0) {
        if s >= path.length() {
            break;
        }
        let (p, h) = path.at(s);
        *slot = Some((p, h));
        let next = s + v * STEP_S;
        if !cleared && next >= s_cross {
            if clear(k, s) {
                cleared = true;
            } else {
                waited += 1;
                if waited as f64 * STEP_S > MAX_WAIT_S {
                    break;
                }
                continue;
            }
        }
        s = next;
    }
}

fn cyclists(
    net: &Network,
    rec: &Recording,
    cfg: &RoadUsers,
    chains: &[Vec<usize>],
    rng: &mut SplitMix64,
) -> Vec<UserTrack> {
    let d = net.lane_width_m / 2.0 - CYCLIST_EDGE_M;
    let mut out = Vec::new();
    for chain in chains
        .iter()
        .filter(|c| net.lanes[c[0]].predecessors.is_empty())
    {
        let path = Path::new(offset(&chain_points(net, chain), -d));
        // (arc length, speed, track) of the cyclists on this path, in order of arrival.
        let mut riders: Vec<(f64, f64, usize)> = Vec::new();
        let starts = arrivals(rng, cfg.cyclists_per_min, rec.steps);
        let speeds: Vec<f64> = starts
            .iter()
            .map(|_| rng.uniform(cfg.cyclist_speed_mps.0, cfg.cyclist_speed_mps.1))
            .collect();
        let first = out.len();
        let mut next_start = 0;
        for k in 0..rec.steps {
            if next_start < starts.len() && starts[next_start] == k {
                if riders.iter().all(|r| r.0 > 10.0 || r.0 >= path.length()) {
                    riders.push((0.0, speeds[next_start], out.len()));
                    out.push(UserTrack {
                        kind: UserKind::Cyclist,
                        poses: vec![None; rec.steps],
                    });
                }
                next_start += 1;
            }
            // Move in arrival order: each keeps 6 m behind the one ahead.
            let mut ahead = f64::INFINITY;
            for r in riders.iter_mut() {
                if r.0 >= path.length() {
                    continue;
                }
                let s = (r.0 + r.1 * STEP_S).min(ahead - 6.0).max(r.0);
                r.0 = s;
                ahead = s;
                if s < path.length() {
                    out[r.2].poses[k] = Some(path.at(s));
                }
            }
        }
        debug_assert!(out.len() >= first);
    }
    out
}

fn parked(
    net: &Network,
    steps: usize,
    cfg: &RoadUsers,
    chains: &[Vec<usize>],
    rng: &mut SplitMix64,
) -> Vec<UserTrack> {
    let mut out = Vec::new();
    if rng.unit() >= cfg.parked_share {
        return out;
    }
    let d = net.lane_width_m / 2.0 + SHOULDER_OFFSET_M;
    for chain in chains {
        if rng.unit() < 0.3 {
            continue;
        }
        let path = Path::new(offset(&chain_points(net, chain), -d));
        let row = rng.uniform(cfg.parked_row_m.0, cfg.parked_row_m.1);
        if path.length() < 30.0 {
            continue;
        }
        let start = rng.uniform(5.0, (path.length() - row).max(5.0));
        let mut s = start;
        while s < (start + row).min(path.length() - 5.0) {
            let pose = path.at(s);
            out.push(UserTrack {
                kind: UserKind::Parked,
                poses: vec![Some(pose); steps],
            });
            s += rng.uniform(cfg.parked_spacing_m.0, cfg.parked_spacing_m.1);
        }
    }
    out
}

/// The other road users of a network over a recorded simulation.
pub fn road_users(
    net: &Network,
    rec: &Recording,
    cfg: &RoadUsers,
    rng: &mut SplitMix64,
) -> Vec<UserTrack> {
    let chains = edge_chains(net);
    let mut out = Vec::new();
    match net.family {
        Family::FourWay | Family::TJunction | Family::Roundabout => {
            out.extend(pedestrians(net, rec, cfg, &chains, rng));
        }
        Family::Straight | Family::GentleCurve | Family::SharpCurve | Family::SBend => {
            out.extend(cyclists(net, rec, cfg, &chains, rng));
            out.extend(parked(net, rec.steps, cfg, &chains, rng));
        }
        Family::OnRamp | Family::Hairpin => {}
    }
    out
}
