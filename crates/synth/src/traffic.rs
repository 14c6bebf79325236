//! Traffic on a generated network: vehicles follow random routes through the lane
//! graph with the Intelligent Driver Model (IDM), a curvature speed limit
//! (lateral acceleration ≤ [`MAX_LAT_ACCEL_MPS2`]), yielding at merges (gap
//! acceptance), exclusive occupation of conflicting intersection connectors, and
//! occasional lane changes with a smooth lateral profile.

use common::SplitMix64;
use frenet::Point2;

use crate::road::Network;

/// Simulation step, seconds (the recording rate, 10 Hz).
pub const STEP_S: f64 = 0.1;
/// Largest lateral acceleration allowed by the curvature speed limit, m/s².
pub const MAX_LAT_ACCEL_MPS2: f64 = 3.0;
/// Vehicle length, metres.
pub const VEHICLE_LENGTH_M: f64 = 4.6;
/// Vehicle width, metres.
pub const VEHICLE_WIDTH_M: f64 = 1.9;

// IDM parameters (acceleration and deceleration vary per driver).
const IDM_GAP_M: f64 = 2.0;
const IDM_HEADWAY_S: f64 = 1.2;
const MAX_BRAKE_MPS2: f64 = 7.0;
const LOOKAHEAD_M: f64 = 120.0;
const LANE_CHANGE_S: f64 = 4.0;
/// Rate at which a vehicle considers a lane change, per second.
const LANE_CHANGE_RATE_PER_S: f64 = 0.2;

/// Lane geometry precomputed for the simulation.
pub(crate) struct LaneGeom {
    /// Cumulative arc length at each point.
    pub(crate) s: Vec<f64>,
    /// Total length, metres.
    pub(crate) length: f64,
    /// Largest curvature over the lane, 1/m.
    curvature: f64,
}

pub(crate) fn geom(points: &[Point2]) -> LaneGeom {
    let mut s = vec![0.0];
    for w in points.windows(2) {
        s.push(s[s.len() - 1] + w[0].distance(w[1]));
    }
    let curvature = points
        .windows(3)
        .map(|w| {
            let h1 = (w[1].y - w[0].y).atan2(w[1].x - w[0].x);
            let h2 = (w[2].y - w[1].y).atan2(w[2].x - w[1].x);
            (h2 - h1).sin().atan2((h2 - h1).cos()).abs()
                / (0.5 * (w[0].distance(w[1]) + w[1].distance(w[2]))).max(1e-9)
        })
        .fold(0.0, f64::max);
    LaneGeom {
        length: s[s.len() - 1],
        s,
        curvature,
    }
}

/// Position and heading at arc length `s` along lane points.
pub(crate) fn at(points: &[Point2], g: &LaneGeom, s: f64) -> (Point2, f64) {
    let s = s.clamp(0.0, g.length);
    let i = g.s.partition_point(|&x| x <= s).clamp(1, points.len() - 1);
    let (a, b) = (points[i - 1], points[i]);
    let seg = (g.s[i] - g.s[i - 1]).max(1e-12);
    let t = ((s - g.s[i - 1]) / seg).clamp(0.0, 1.0);
    (
        Point2::new(a.x + t * (b.x - a.x), a.y + t * (b.y - a.y)),
        (b.y - a.y).atan2(b.x - a.x),
    )
}

/// One simulated vehicle's recorded pose at a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Centre, city frame.
    pub position: Point2,
    /// Heading, radians.
    pub heading_rad: f64,
    /// Lane it is on.
    pub lane: usize,
    /// Lateral offset from the lane centerline (non-zero only during a lane change), metres.
    pub offset_m: f64,
}

/// The recorded simulation: per vehicle, one optional pose per step.
#[derive(Clone, Debug)]
pub struct Recording {
    /// `tracks[v][step]`.
    pub tracks: Vec<Vec<Option<Pose>>>,
    /// Steps simulated.
    pub steps: usize,
}

struct Vehicle {
    /// IDM maximum acceleration and comfortable deceleration of this driver, m/s².
    a_max: f64,
    b_comf: f64,
    /// Desired speed of this driver before the curvature limit, and its base value, m/s.
    v_base: f64,
    route: Vec<usize>,
    at: usize,
    s: f64,
    v: f64,
    v0: f64,
    /// Lane change: initial offset (m) and the step it started.
    change: Option<(f64, usize)>,
    alive: bool,
    /// Lane whose entry this vehicle holds a reservation for.
    reserved: Option<usize>,
}

fn random_route(net: &Network, start: usize, rng: &mut SplitMix64) -> Vec<usize> {
    let mut route = vec![start];
    let mut cur = start;
    while route.len() < 80 {
        // Never revisit a lane: a roundabout is left within one revolution.
        let options: Vec<usize> = net.lanes[cur]
            .successors
            .iter()
            .copied()
            .filter(|s| !route.contains(s))
            .collect();
        if options.is_empty() {
            break;
        }
        cur = options[rng.range(0, options.len() - 1)];
        route.push(cur);
    }
    // A route ends where the road ends: if the walk stopped elsewhere (every
    // successor already visited), continue along the shortest path to a sink.
    if !net.lanes[cur].successors.is_empty() {
        route.extend(path_to_sink(net, cur));
    }
    route
}

/// Shortest lane path (excluding `from`) from `from` to a lane without successors.
fn path_to_sink(net: &Network, from: usize) -> Vec<usize> {
    let n = net.lanes.len();
    let mut parent = vec![usize::MAX; n];
    let mut queue = std::collections::VecDeque::from([from]);
    parent[from] = from;
    while let Some(l) = queue.pop_front() {
        if net.lanes[l].successors.is_empty() {
            let mut path = vec![l];
            let mut cur = l;
            while parent[cur] != from {
                cur = parent[cur];
                path.push(cur);
            }
            path.reverse();
            return path;
        }
        for &s in &net.lanes[l].successors {
            if parent[s] == usize::MAX {
                parent[s] = l;
                queue.push_back(s);
            }
        }
    }
    Vec::new()
}

/// Simulates `steps` steps of traffic on `net`.
pub fn simulate(net: &Network, steps: usize, rng: &mut SplitMix64) -> Recording {
    let lanes = &net.lanes;
    let g: Vec<LaneGeom> = lanes.iter().map(|l| geom(&l.points)).collect();
    let zones = merge_zones(net, &g);
    let sources: Vec<usize> = (0..lanes.len())
        .filter(|&i| lanes[i].predecessors.is_empty())
        .collect();
    let rates: Vec<f64> = sources.iter().map(|_| rng.uniform(0.08, 0.3)).collect();
    let desired = match net.family {
        crate::Family::Straight | crate::Family::GentleCurve | crate::Family::OnRamp => (8.0, 21.0),
        crate::Family::FourWay | crate::Family::TJunction => (5.0, 12.0),
        _ => (6.0, 14.0),
    };
    let mut vehicles: Vec<Vehicle> = Vec::new();
    let mut tracks: Vec<Vec<Option<Pose>>> = Vec::new();
    // Occupancy: per lane, (s, vehicle) of vehicles on it.
    let mut occupancy: Vec<Vec<(f64, usize)>> = vec![Vec::new(); lanes.len()];
    let mut reserved_by: Vec<Option<usize>> = vec![None; lanes.len()];

    for step in 0..steps {
        // Spawning at source lanes.
        for (k, &src) in sources.iter().enumerate() {
            // 25 m clear ahead, on the source lane and the lanes right after it.
            let free = occupancy[src].iter().all(|&(s, _)| s > 25.0)
                && lanes[src]
                    .successors
                    .iter()
                    .all(|&n| occupancy[n].iter().all(|&(s, _)| g[src].length + s > 25.0));
            if free && rng.unit() < rates[k] * STEP_S {
                let v0 = rng.uniform(desired.0, desired.1);
                vehicles.push(Vehicle {
                    a_max: rng.uniform(1.2, 2.8),
                    b_comf: rng.uniform(2.0, 3.5),
                    v_base: v0,
                    route: random_route(net, src, rng),
                    at: 0,
                    s: 0.0,
                    v: 0.7 * v0,
                    v0,
                    change: None,
                    alive: true,
                    reserved: None,
                });
                tracks.push(vec![None; steps]);
                occupancy[src].push((0.0, vehicles.len() - 1));
            }
        }

        // Drivers change their mind about speed now and then (about every 6 s).
        for veh in vehicles.iter_mut().filter(|v| v.alive) {
            if rng.unit() < STEP_S / 6.0 {
                veh.v0 = (veh.v_base * rng.uniform(0.6, 1.25)).max(2.0);
            }
        }
        // Accelerations (computed from the state at the start of the step).
        let mut accel = vec![0.0; vehicles.len()];
        for (i, veh) in vehicles.iter().enumerate() {
            if !veh.alive {
                continue;
            }
            // Leader and stop lines along the route.
            let mut gap = f64::INFINITY;
            let mut leader_v = 0.0;
            let mut dist = -veh.s;
            let mut curvature: f64 = 0.0;
            for (k, &l) in veh.route[veh.at..].iter().enumerate() {
                if dist > LOOKAHEAD_M {
                    break;
                }
                if dist < 40.0 {
                    curvature = curvature.max(g[l].curvature);
                }
                // Entering lane `l` (not the current one) may need permission: wait
                // with the front bumper 1 m before the yield line.
                let prev = if k > 0 {
                    Some(veh.route[veh.at + k - 1])
                } else {
                    None
                };
                if let Some(prev) = prev
                    && guarded(lanes, prev, l)
                    && veh.reserved != Some(l)
                {
                    let d = dist - zones.stop_back[prev] - VEHICLE_LENGTH_M / 2.0 - 1.0;
                    if d < gap {
                        gap = d;
                        leader_v = 0.0;
                    }
                    break;
                }
                // Vehicles that just took another branch at a diverge are still here.
                if let Some(prev) = prev {
                    for &other in lanes[prev].successors.iter().filter(|&&o| o != l) {
                        for &(s, j) in &occupancy[other] {
                            if j != i && s < VEHICLE_LENGTH_M + 4.0 {
                                let d = dist + s - VEHICLE_LENGTH_M;
                                if d < gap {
                                    gap = d;
                                    leader_v = vehicles[j].v;
                                }
                            }
                        }
                    }
                }
                for &(s, j) in &occupancy[l] {
                    if j != i && (k > 0 || s > veh.s) {
                        let d = dist + s - VEHICLE_LENGTH_M;
                        if d < gap {
                            gap = d;
                            leader_v = vehicles[j].v;
                        }
                    }
                }
                // While changing lanes, also follow vehicles ahead on the lanes it comes from.
                if let Some(old) = veh
                    .change
                    .and_then(|(d0, start)| old_side(&lanes[l], change_offset(d0, start, step)))
                {
                    let scale = g[old].length / g[l].length.max(1e-9);
                    for &(s, j) in &occupancy[old] {
                        if j != i && (k > 0 || s > veh.s * scale) {
                            let d = dist + s / scale - VEHICLE_LENGTH_M;
                            if d < gap {
                                gap = d;
                                leader_v = vehicles[j].v;
                            }
                        }
                    }
                }
                // A vehicle holding a reservation to merge into `l`: stop before the merge zone.
                if k > 0
                    && let Some(j) = reserved_by[l]
                    && j != i
                    && !lanes[veh.route[veh.at + k - 1]].minor
                {
                    let d = dist - zones.merge_zone[l] - VEHICLE_LENGTH_M / 2.0 - 1.0;
                    if d < gap {
                        gap = d;
                        leader_v = 0.0;
                    }
                }
                dist += g[l].length;
            }
            let v_curve = if curvature > 1e-6 {
                (MAX_LAT_ACCEL_MPS2 / curvature).sqrt()
            } else {
                f64::INFINITY
            };
            let v0 = veh.v0.min(v_curve).max(1.0);
            let free = 1.0 - (veh.v / v0).powi(4);
            let interaction = if gap.is_finite() {
                let s_star = IDM_GAP_M
                    + veh.v * IDM_HEADWAY_S
                    + veh.v * (veh.v - leader_v) / (2.0 * (veh.a_max * veh.b_comf).sqrt());
                (s_star.max(0.0) / gap.max(0.1)).powi(2)
            } else {
                0.0
            };
            accel[i] = (veh.a_max * (free - interaction)).clamp(-MAX_BRAKE_MPS2, veh.a_max);
        }

        // Move, change lanes, record.
        for i in 0..vehicles.len() {
            if !vehicles[i].alive {
                continue;
            }
            let a = accel[i];
            let veh = &mut vehicles[i];
            let v_new = (veh.v + a * STEP_S).max(0.0);
            veh.s += 0.5 * (veh.v + v_new) * STEP_S;
            veh.v = v_new;
            while veh.s > g[veh.route[veh.at]].length {
                veh.s -= g[veh.route[veh.at]].length;
                veh.at += 1;
                if veh.at >= veh.route.len() {
                    veh.alive = false;
                    break;
                }
            }
            if !veh.alive {
                if let Some(r) = veh.reserved.take() {
                    reserved_by[r] = None;
                }
                continue;
            }
            let lane = veh.route[veh.at];
            if veh.reserved == Some(lane) && veh.s > VEHICLE_LENGTH_M + 2.0 {
                reserved_by[lane] = None;
                veh.reserved = None;
            }
        }
        // Lane changes (rare, on straight multi-lane segments with room).
        for (i, veh) in vehicles.iter_mut().enumerate() {
            if !veh.alive || veh.change.is_some() || rng.unit() > LANE_CHANGE_RATE_PER_S * STEP_S {
                continue;
            }
            let lane = veh.route[veh.at];
            let l = &lanes[lane];
            if l.is_intersection
                || g[lane].length - veh.s < 15.0
                || g[lane].curvature > 1.0 / 150.0
                || near_merge(lanes, lane)
            {
                continue;
            }
            let options: Vec<(usize, f64)> = [(l.left, 1.0), (l.right, -1.0)]
                .into_iter()
                .filter_map(|(n, side)| n.map(|n| (n, side)))
                .collect();
            if options.is_empty() {
                continue;
            }
            let (target, side) = options[rng.range(0, options.len() - 1)];
            if near_merge(lanes, target) || reserved_by[target].is_some() {
                continue;
            }
            let frac = veh.s / g[lane].length;
            let s_new = frac * g[target].length;
            let clear = occupancy[target]
                .iter()
                .all(|&(s, _)| (s - s_new).abs() > 16.0)
                && lanes[target].successors.iter().all(|&n| {
                    occupancy[n]
                        .iter()
                        .all(|&(s, _)| s + g[target].length - s_new > 16.0)
                })
                && lanes[target].predecessors.iter().all(|&p| {
                    occupancy[p]
                        .iter()
                        .all(|&(s, _)| g[p].length - s + s_new > 20.0)
                });
            if !clear {
                continue;
            }
            let route = random_route(net, target, rng);
            // The vehicle starts on the old lane's side of the new lane.
            veh.change = Some((-side * net.lane_width_m, step));
            veh.route = route;
            veh.at = 0;
            veh.s = s_new;
            occupancy[target].push((s_new, i));
        }
        // Record and rebuild occupancy.
        for o in &mut occupancy {
            o.clear();
        }
        for (i, veh) in vehicles.iter_mut().enumerate() {
            if !veh.alive {
                continue;
            }
            let lane = veh.route[veh.at];
            let (p, h) = at(&lanes[lane].points, &g[lane], veh.s);
            let mut offset = 0.0;
            if let Some((d0, start)) = veh.change {
                offset = change_offset(d0, start, step);
                if offset == 0.0 {
                    veh.change = None;
                }
            }
            let position = Point2::new(p.x - offset * h.sin(), p.y + offset * h.cos());
            tracks[i][step] = Some(Pose {
                position,
                heading_rad: h,
                lane,
                offset_m: offset,
            });
            occupancy[lane].push((veh.s, i));
            // While changing lanes the vehicle still occupies the lane it comes from.
            if let Some(old) = old_side(&lanes[lane], offset) {
                occupancy[old].push((veh.s * g[old].length / g[lane].length.max(1e-9), i));
            }
        }
        // Reservations for the next entries (in vehicle order: deterministic).
        for i in 0..vehicles.len() {
            let veh = &vehicles[i];
            if !veh.alive || veh.reserved.is_some() || veh.at + 1 >= veh.route.len() {
                continue;
            }
            let lane = veh.route[veh.at];
            let next = veh.route[veh.at + 1];
            if guarded(lanes, lane, next)
                && g[lane].length - veh.s < 25.0 + zones.stop_back[lane]
                && may_enter(
                    net,
                    &vehicles,
                    &occupancy,
                    &reserved_by,
                    &g,
                    &zones,
                    i,
                    lane,
                    next,
                )
            {
                reserved_by[next] = Some(i);
                vehicles[i].reserved = Some(next);
            }
        }
    }
    Recording { tracks, steps }
}

/// Whether moving from `from` into `to` needs a reservation: entering an
/// intersection connector that has conflicts, or merging from a minor lane.
fn guarded(lanes: &[crate::road::SynLane], from: usize, to: usize) -> bool {
    lanes[to].is_intersection && !lanes[to].conflicts.is_empty() || lanes[from].minor
}

/// Whether a lane is at or shortly before a merge (a lane with several predecessors
/// within four lanes downstream) or just after one: no lane changes there.
fn near_merge(lanes: &[crate::road::SynLane], lane: usize) -> bool {
    let merges = |l: usize| lanes[l].predecessors.len() > 1;
    if lanes[lane].predecessors.iter().any(|&p| merges(p)) {
        return true;
    }
    let mut frontier = vec![lane];
    for _ in 0..5 {
        if frontier.iter().any(|&l| merges(l)) {
            return true;
        }
        frontier = frontier
            .iter()
            .flat_map(|&l| lanes[l].successors.iter().copied())
            .collect();
    }
    false
}

/// Where merging traffic must wait.
struct MergeZones {
    /// Per minor lane: distance from its end back to its yield line, where it is
    /// still [`MERGE_CLEARANCE_M`] from the major lanes it merges with, metres.
    stop_back: Vec<f64>,
    /// Per merge target: the longest `stop_back` of its minor predecessors, metres.
    merge_zone: Vec<f64>,
}

/// Clearance between a waiting vehicle's lane and the major lane, metres.
const MERGE_CLEARANCE_M: f64 = 3.5;

fn merge_zones(net: &Network, g: &[LaneGeom]) -> MergeZones {
    let lanes = &net.lanes;
    let mut stop_back = vec![0.0_f64; lanes.len()];
    let mut merge_zone = vec![0.0_f64; lanes.len()];
    for (m, lane) in lanes.iter().enumerate().filter(|(_, l)| l.minor) {
        for &target in &lane.successors {
            // Major lanes: the target's other predecessors and their upstream lanes
            // within 80 m (a shallow ramp runs beside several of them).
            let mut majors: Vec<usize> = Vec::new();
            let mut frontier: Vec<(usize, f64)> = lanes[target]
                .predecessors
                .iter()
                .filter(|&&p| p != m)
                .map(|&p| (p, 0.0))
                .collect();
            while let Some((l, upstream)) = frontier.pop() {
                if majors.contains(&l) || lanes[l].minor {
                    continue;
                }
                majors.push(l);
                let reach = upstream + g[l].length;
                if reach < 80.0 {
                    frontier.extend(lanes[l].predecessors.iter().map(|&q| (q, reach)));
                }
            }
            let far = |p: &Point2| {
                majors.iter().all(|&q| {
                    lanes[q].points.windows(2).all(|w| {
                        let (ex, ey) = (w[1].x - w[0].x, w[1].y - w[0].y);
                        let t = (((p.x - w[0].x) * ex + (p.y - w[0].y) * ey)
                            / (ex * ex + ey * ey).max(1e-12))
                        .clamp(0.0, 1.0);
                        p.distance(Point2::new(w[0].x + t * ex, w[0].y + t * ey))
                            >= MERGE_CLEARANCE_M
                    })
                })
            };
            let k = (0..lane.points.len())
                .rev()
                .find(|&k| far(&lane.points[k]))
                .unwrap_or(0);
            let back = g[m].length - g[m].s[k];
            stop_back[m] = stop_back[m].max(back);
            merge_zone[target] = merge_zone[target].max(back);
        }
    }
    MergeZones {
        stop_back,
        merge_zone,
    }
}

/// Lateral offset (metres) at `step` of a lane change that started at `start` with offset `d0`.
fn change_offset(d0: f64, start: usize, step: usize) -> f64 {
    let t = ((step.saturating_sub(start)) as f64 * STEP_S / LANE_CHANGE_S).min(1.0);
    d0 * (1.0 - t * t * (3.0 - 2.0 * t))
}

/// The lane a vehicle with lateral `offset` on `lane` is coming from, if it is changing lanes.
fn old_side(lane: &crate::road::SynLane, offset: f64) -> Option<usize> {
    if offset > 0.0 {
        lane.left
    } else if offset < 0.0 {
        lane.right
    } else {
        None
    }
}

/// Whether vehicle `i`, on lane `from`, may enter lane `to` now.
#[allow(clippy::too_many_arguments)]
fn may_enter(
    net: &Network,
    vehicles: &[Vehicle],
    occupancy: &[Vec<(f64, usize)>],
    reserved_by: &[Option<usize>],
    g: &[LaneGeom],
    zones: &MergeZones,
    i: usize,
    from: usize,
    to: usize,
) -> bool {
    if vehicles[i].reserved == Some(to) {
        return true;
    }
    if reserved_by[to].is_some_and(|j| j != i) {
        return false;
    }
    let lanes = &net.lanes;
    let occupied = |l: usize| {
        occupancy[l].iter().any(|&(_, j)| j != i) || reserved_by[l].is_some_and(|j| j != i)
    };
    // Intersection connectors: exclusive with their conflicts.
    if lanes[to].is_intersection && !lanes[to].conflicts.is_empty() {
        return !occupied(to) && lanes[to].conflicts.iter().all(|&c| !occupied(c));
    }
    // Merge from a minor lane: gap acceptance against the major predecessors.
    if lanes[from].minor {
        let merge_zone = zones.merge_zone[to];
        if occupancy[to]
            .iter()
            .any(|&(s, j)| j != i && s < VEHICLE_LENGTH_M + 6.0)
        {
            return false;
        }
        for &p in lanes[to].predecessors.iter().filter(|&&p| p != from) {
            // Major vehicles within reach of the merge point: upstream along predecessors.
            let mut frontier = vec![(p, 0.0)];
            while let Some((l, extra)) = frontier.pop() {
                for &(s, j) in &occupancy[l] {
                    let to_merge = g[l].length - s + extra;
                    if j != i && to_merge < merge_zone + 8.0 + vehicles[j].v * 3.5 {
                        return false;
                    }
                }
                let reach = g[l].length + extra;
                if reach < 80.0 {
                    frontier.extend(
                        lanes[l]
                            .predecessors
                            .iter()
                            .filter(|&&q| !lanes[q].minor)
                            .map(|&q| (q, reach)),
                    );
                }
            }
        }
    }
    true
}
