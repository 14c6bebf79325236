//! Road networks: geometry primitives, two-way multi-lane roads split into lane
//! segments, junctions (intersections, roundabouts, merges), one builder per family.

use common::SplitMix64;
use frenet::Point2;
use scene::TurnDirection;

use crate::Family;

/// Lane width, metres (the Argoverse API's 3.8 m polygons, slightly varied per network).
const LANE_WIDTH_RANGE_M: (f64, f64) = (3.5, 3.9);
/// Spacing of centerline points, metres (Argoverse: about 1–2 m).
const POINT_SPACING_M: f64 = 1.5;
/// Lane segment lengths, metres.
const SEGMENT_RANGE_M: (f64, f64) = (12.0, 30.0);

/// One lane of a generated network (links are indices into [`Network::lanes`]).
#[derive(Clone, Debug)]
pub struct SynLane {
    /// Centerline, driving order.
    pub points: Vec<Point2>,
    /// Lanes this one leads into.
    pub successors: Vec<usize>,
    /// Lanes leading into this one.
    pub predecessors: Vec<usize>,
    /// Same-direction neighbour to the left.
    pub left: Option<usize>,
    /// Same-direction neighbour to the right.
    pub right: Option<usize>,
    /// Inside a junction.
    pub is_intersection: bool,
    /// Turn made (junction connectors).
    pub turn: TurnDirection,
    /// Governed by a traffic control (intersection connectors).
    pub traffic_control: bool,
    /// Part of the family's road feature (curve, connector, ring, ramp): the
    /// focal agent is chosen to drive on one.
    pub feature: bool,
    /// Yields at its end to the other predecessors of its successor (ramp, roundabout entry).
    pub minor: bool,
    /// Intersection connectors that may not be occupied at the same time.
    pub conflicts: Vec<usize>,
}

/// A generated road network in its city frame.
#[derive(Clone, Debug)]
pub struct Network {
    /// Its family.
    pub family: Family,
    /// The lanes.
    pub lanes: Vec<SynLane>,
    /// Lane width used, metres.
    pub lane_width_m: f64,
}

/// Straight or circular piece of a road axis.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Piece {
    Straight(f64),
    /// Radius (metres) and signed turn (radians, positive = left).
    Arc(f64, f64),
}

/// Dense points along a sequence of pieces from `start` heading `heading`.
pub(crate) fn trace(start: Point2, heading: f64, pieces: &[Piece]) -> Vec<Point2> {
    let step = 0.5;
    let mut pts = vec![start];
    let (mut p, mut h) = (start, heading);
    for &piece in pieces {
        let (len, curvature) = match piece {
            Piece::Straight(l) => (l, 0.0),
            Piece::Arc(r, a) => (r * a.abs(), a.signum() / r),
        };
        let n = (len / step).ceil().max(1.0) as usize;
        let ds = len / n as f64;
        for _ in 0..n {
            let dh = curvature * ds;
            let mid = h + dh / 2.0;
            // Exact chord of a circular (or straight) step.
            let chord = if dh.abs() > 1e-12 {
                2.0 * (dh / 2.0).sin() / curvature
            } else {
                ds
            };
            p = Point2::new(p.x + chord * mid.cos(), p.y + chord * mid.sin());
            h += dh;
            pts.push(p);
        }
    }
    pts
}

/// Resamples a polyline to points about `spacing` apart (ends kept).
pub(crate) fn resample(points: &[Point2], spacing: f64) -> Vec<Point2> {
    let len: f64 = points.windows(2).map(|w| w[0].distance(w[1])).sum();
    let n = ((len / spacing).round() as usize).max(1) + 1;
    scene::resample_by_arc_length(points, n)
}

/// Offsets a polyline by `d` metres to the left (normals from neighbouring points).
pub(crate) fn offset(points: &[Point2], d: f64) -> Vec<Point2> {
    let n = points.len();
    (0..n)
        .map(|i| {
            let (a, b) = (points[i.saturating_sub(1)], points[(i + 1).min(n - 1)]);
            let (tx, ty) = (b.x - a.x, b.y - a.y);
            let len = tx.hypot(ty).max(1e-12);
            Point2::new(points[i].x - d * ty / len, points[i].y + d * tx / len)
        })
        .collect()
}

/// A cubic Bézier from `p0` leaving along `h0` to `p3` arriving along `h3` (radians).
pub(crate) fn bezier(p0: Point2, h0: f64, p3: Point2, h3: f64) -> Vec<Point2> {
    let l = p0.distance(p3) / 3.0;
    bezier_with(p0, h0, l, p3, h3, l)
}

/// A cubic Bézier with explicit control-arm lengths at the start (`l0`) and end (`l3`).
pub(crate) fn bezier_with(
    p0: Point2,
    h0: f64,
    l0: f64,
    p3: Point2,
    h3: f64,
    l3: f64,
) -> Vec<Point2> {
    let p1 = Point2::new(p0.x + l0 * h0.cos(), p0.y + l0 * h0.sin());
    let p2 = Point2::new(p3.x - l3 * h3.cos(), p3.y - l3 * h3.sin());
    let dense: Vec<Point2> = (0..=200)
        .map(|k| {
            let t = k as f64 / 200.0;
            let u = 1.0 - t;
            let (a, b, c, e) = (u * u * u, 3.0 * u * u * t, 3.0 * u * t * t, t * t * t);
            Point2::new(
                a * p0.x + b * p1.x + c * p2.x + e * p3.x,
                a * p0.y + b * p1.y + c * p2.y + e * p3.y,
            )
        })
        .collect();
    resample(&dense, POINT_SPACING_M)
}

fn heading_at_end(points: &[Point2]) -> f64 {
    let (a, b) = (points[points.len() - 2], points[points.len() - 1]);
    (b.y - a.y).atan2(b.x - a.x)
}

fn heading_at_start(points: &[Point2]) -> f64 {
    let (a, b) = (points[0], points[1]);
    (b.y - a.y).atan2(b.x - a.x)
}

/// Largest curvature (1/m) along a dense polyline, from consecutive turn angles.
fn max_curvature(points: &[Point2]) -> f64 {
    points
        .windows(3)
        .map(|w| {
            let h1 = (w[1].y - w[0].y).atan2(w[1].x - w[0].x);
            let h2 = (w[2].y - w[1].y).atan2(w[2].x - w[1].x);
            let turn = (h2 - h1).sin().atan2((h2 - h1).cos()).abs();
            turn / (0.5 * (w[0].distance(w[1]) + w[1].distance(w[2]))).max(1e-9)
        })
        .fold(0.0, f64::max)
}

/// Builds a network lane by lane.
struct Builder {
    lanes: Vec<SynLane>,
}

impl Builder {
    fn add(&mut self, points: Vec<Point2>, feature: bool) -> usize {
        self.lanes.push(SynLane {
            points,
            successors: Vec::new(),
            predecessors: Vec::new(),
            left: None,
            right: None,
            is_intersection: false,
            turn: TurnDirection::None,
            traffic_control: false,
            feature,
            minor: false,
            conflicts: Vec::new(),
        });
        self.lanes.len() - 1
    }

    fn link(&mut self, from: usize, to: usize) {
        if !self.lanes[from].successors.contains(&to) {
            self.lanes[from].successors.push(to);
            self.lanes[to].predecessors.push(from);
        }
    }
}

/// Lanes of a two-way road: per direction, per lane (0 = next to the axis), the
/// chain of segment indices in driving order.
struct Road {
    forward: Vec<Vec<usize>>,
    backward: Vec<Vec<usize>>,
}

/// Adds a two-way road along `axis` (dense points): `n_fwd` lanes driving along it
/// on its right, `n_bwd` against it on its left. Segments of parallel lanes share
/// their cut points, so neighbours line up.
fn road(
    b: &mut Builder,
    axis: &[Point2],
    n_fwd: usize,
    n_bwd: usize,
    width: f64,
    rng: &mut SplitMix64,
    feature_curvature: f64,
) -> Road {
    let axis = resample(axis, 0.5);
    // Cut points along the axis (indices into the dense axis).
    let mut cuts = vec![0usize];
    let mut acc = 0.0;
    let mut target = rng.uniform(SEGMENT_RANGE_M.0, SEGMENT_RANGE_M.1);
    for i in 1..axis.len() {
        acc += axis[i - 1].distance(axis[i]);
        if acc >= target && axis.len() - 1 - i > 10 {
            cuts.push(i);
            acc = 0.0;
            target = rng.uniform(SEGMENT_RANGE_M.0, SEGMENT_RANGE_M.1);
        }
    }
    cuts.push(axis.len() - 1);
    let mut chains = |count: usize, sign: f64, reverse: bool| -> Vec<Vec<usize>> {
        (0..count)
            .map(|k| {
                let d = sign * (k as f64 + 0.5) * width;
                let line = offset(&axis, d);
                let mut pieces: Vec<Vec<Point2>> = cuts
                    .windows(2)
                    .map(|c| line[c[0]..=c[1]].to_vec())
                    .collect();
                if reverse {
                    pieces.reverse();
                    for p in &mut pieces {
                        p.reverse();
                    }
                }
                let ids: Vec<usize> = pieces
                    .into_iter()
                    .map(|p| {
                        let feature = max_curvature(&p) > feature_curvature;
                        b.add(resample(&p, POINT_SPACING_M), feature)
                    })
                    .collect();
                for w in ids.windows(2) {
                    b.link(w[0], w[1]);
                }
                ids
            })
            .collect()
    };
    let forward = chains(n_fwd, -1.0, false);
    let backward = chains(n_bwd, 1.0, true);
    for dir in [&forward, &backward] {
        for k in 1..dir.len() {
            for (&inner, &outer) in dir[k - 1].iter().zip(&dir[k]) {
                b.lanes[inner].right = Some(outer);
                b.lanes[outer].left = Some(inner);
            }
        }
    }
    Road { forward, backward }
}

fn rotate(p: Point2, c: (f64, f64)) -> Point2 {
    Point2::new(c.0 * p.x - c.1 * p.y, c.1 * p.x + c.0 * p.y)
}

/// Adds a connector from the end of lane `from` to the start of lane `to`.
fn connect(b: &mut Builder, from: usize, to: usize, turn: TurnDirection) -> usize {
    let (a, c) = (&b.lanes[from].points, &b.lanes[to].points);
    let l = a[a.len() - 1].distance(c[0]) / 3.0;
    connect_with(b, from, to, turn, (l, l))
}

/// Like [`connect`], with explicit Bézier control-arm lengths (start, end), metres.
fn connect_with(
    b: &mut Builder,
    from: usize,
    to: usize,
    turn: TurnDirection,
    arms: (f64, f64),
) -> usize {
    let (a, c) = (&b.lanes[from].points, &b.lanes[to].points);
    let line = bezier_with(
        a[a.len() - 1],
        heading_at_end(a),
        arms.0,
        c[0],
        heading_at_start(c),
        arms.1,
    );
    let id = b.add(line, true);
    b.lanes[id].is_intersection = true;
    b.lanes[id].turn = turn;
    b.lanes[id].traffic_control = true;
    b.link(from, id);
    b.link(id, to);
    id
}

fn classify(h_in: f64, h_out: f64) -> TurnDirection {
    let d = (h_out - h_in).sin().atan2((h_out - h_in).cos());
    if d.abs() < 35f64.to_radians() {
        TurnDirection::None
    } else if d > 0.0 {
        TurnDirection::Left
    } else {
        TurnDirection::Right
    }
}

/// Arms of a junction at `angles` (radians), starting `r0` from the centre: each a
/// two-way road leaving the centre (forward = outgoing).
fn arms(
    b: &mut Builder,
    angles: &[f64],
    r0: f64,
    len: f64,
    lanes: usize,
    width: f64,
    rng: &mut SplitMix64,
) -> Vec<Road> {
    angles
        .iter()
        .map(|&a| {
            let start = Point2::new(r0 * a.cos(), r0 * a.sin());
            road(
                b,
                &trace(start, a, &[Piece::Straight(len)]),
                lanes,
                lanes,
                width,
                rng,
                f64::INFINITY,
            )
        })
        .collect()
}

/// Marks intersection connectors that come within 4 m of each other or share a
/// successor as conflicting.
fn mark_conflicts(b: &mut Builder, connectors: &[usize]) {
    for (i, &a) in connectors.iter().enumerate() {
        for &c in &connectors[i + 1..] {
            let (la, lc) = (&b.lanes[a], &b.lanes[c]);
            let shared = la.successors.iter().any(|s| lc.successors.contains(s));
            let near = la
                .points
                .iter()
                .any(|p| lc.points.iter().any(|q| p.distance(*q) < 4.0));
            if shared || near {
                b.lanes[a].conflicts.push(c);
                b.lanes[c].conflicts.push(a);
            }
        }
    }
}

/// Generates one network of `family` in a local frame, then moves it to a random
/// position (±5 km) and orientation in its city frame.
pub fn generate(family: Family, rng: &mut SplitMix64) -> Network {
    let mut b = Builder { lanes: Vec::new() };
    let width = rng.uniform(LANE_WIDTH_RANGE_M.0, LANE_WIDTH_RANGE_M.1);
    let sign = if rng.unit() < 0.5 { -1.0 } else { 1.0 };
    let o = Point2::new(0.0, 0.0);
    let deg = f64::to_radians;
    match family {
        Family::Straight => {
            let n = rng.range(1, 4);
            road(
                &mut b,
                &trace(o, 0.0, &[Piece::Straight(rng.uniform(180.0, 260.0))]),
                n,
                n,
                width,
                rng,
                f64::INFINITY,
            );
            // A straight road is its own feature: any lane will do.
            for lane in &mut b.lanes {
                lane.feature = true;
            }
        }
        Family::GentleCurve => {
            let r = rng.uniform(150.0, 600.0);
            let arc = rng.uniform(120.0, 220.0);
            let n = rng.range(1, 3);
            let axis = trace(
                o,
                0.0,
                &[
                    Piece::Straight(50.0),
                    Piece::Arc(r, sign * arc / r),
                    Piece::Straight(50.0),
                ],
            );
            road(&mut b, &axis, n, n, width, rng, 1.0 / 1000.0);
        }
        Family::SharpCurve => {
            let r = rng.uniform(20.0, 80.0);
            let n = rng.range(1, 2);
            let axis = trace(
                o,
                0.0,
                &[
                    Piece::Straight(70.0),
                    Piece::Arc(r, sign * deg(rng.uniform(60.0, 120.0))),
                    Piece::Straight(70.0),
                ],
            );
            road(&mut b, &axis, n, n, width, rng, 1.0 / 200.0);
        }
        Family::SBend => {
            let r = rng.uniform(30.0, 150.0);
            let t = deg(rng.uniform(30.0, 70.0));
            let n = rng.range(1, 2);
            let axis = trace(
                o,
                0.0,
                &[
                    Piece::Straight(50.0),
                    Piece::Arc(r, sign * t),
                    Piece::Straight(rng.uniform(0.0, 20.0)),
                    Piece::Arc(r, -sign * t),
                    Piece::Straight(50.0),
                ],
            );
            road(&mut b, &axis, n, n, width, rng, 1.0 / 300.0);
        }
        Family::Hairpin => {
            let r = rng.uniform(8.0, 15.0);
            let axis = trace(
                o,
                0.0,
                &[
                    Piece::Straight(80.0),
                    Piece::Arc(r, sign * std::f64::consts::PI),
                    Piece::Straight(80.0),
                ],
            );
            road(&mut b, &axis, 1, 1, width.min(0.45 * r), rng, 1.0 / 50.0);
        }
        Family::FourWay | Family::TJunction => {
            let count = if family == Family::FourWay { 4 } else { 3 };
            let skip = rng.range(0, 3);
            let angles: Vec<f64> = (0..4)
                .filter(|&k| count == 4 || k != skip)
                .map(|k| deg(90.0 * k as f64 + rng.uniform(-8.0, 8.0)))
                .collect();
            let lanes = rng.range(1, 2);
            let r0 = 8.0 + lanes as f64 * width;
            let roads = arms(
                &mut b,
                &angles,
                r0,
                rng.uniform(70.0, 110.0),
                lanes,
                width,
                rng,
            );
            let mut connectors = Vec::new();
            for (ia, a) in roads.iter().enumerate() {
                for (ib, c) in roads.iter().enumerate() {
                    if ia == ib {
                        continue;
                    }
                    let h_in = angles[ia] + std::f64::consts::PI;
                    let turn = classify(h_in, angles[ib]);
                    let pairs: Vec<(usize, usize)> = match turn {
                        TurnDirection::None => (0..lanes).map(|k| (k, k)).collect(),
                        TurnDirection::Left => vec![(0, 0)],
                        TurnDirection::Right => vec![(lanes - 1, lanes - 1)],
                    };
                    for (ki, ko) in pairs {
                        let from = *a.backward[ki].last().unwrap_or(&0);
                        let to = c.forward[ko][0];
                        connectors.push(connect(&mut b, from, to, turn));
                    }
                }
            }
            mark_conflicts(&mut b, &connectors);
        }
        Family::Roundabout => {
            let r = rng.uniform(12.0, 35.0);
            let k = rng.range(3, 5);
            let angles: Vec<f64> = (0..k)
                .map(|i| deg(360.0 * i as f64 / k as f64 + rng.uniform(-10.0, 10.0)))
                .collect();
            let r0 = r + 12.0;
            let roads = arms(&mut b, &angles, r0, rng.uniform(70.0, 100.0), 1, width, rng);
            let beta = (10.0 / r).min(0.35 * std::f64::consts::TAU / k as f64 / 2.0);
            // Ring-side control arm short enough that an arm's entry and exit
            // connectors stay on their own side of the arm axis.
            let ring_arm = 0.45 * r * beta.sin();
            let arm_len = 0.4 * (r0 - r);
            // Ring split angles: exit at φ − β, entry at φ + β; circulation counter-clockwise.
            let mut splits: Vec<(f64, usize, bool)> = Vec::new();
            for (i, &a) in angles.iter().enumerate() {
                splits.push(((a - beta).rem_euclid(std::f64::consts::TAU), i, false));
                splits.push(((a + beta).rem_euclid(std::f64::consts::TAU), i, true));
            }
            splits.sort_by(|x, y| x.0.total_cmp(&y.0));
            let ring: Vec<usize> = (0..splits.len())
                .map(|j| {
                    let a0 = splits[j].0;
                    let mut a1 = splits[(j + 1) % splits.len()].0;
                    if a1 <= a0 {
                        a1 += std::f64::consts::TAU;
                    }
                    let start = Point2::new(r * a0.cos(), r * a0.sin());
                    let line = resample(
                        &trace(
                            start,
                            a0 + std::f64::consts::FRAC_PI_2,
                            &[Piece::Arc(r, a1 - a0)],
                        ),
                        POINT_SPACING_M,
                    );
                    let id = b.add(line, true);
                    b.lanes[id].is_intersection = true;
                    id
                })
                .collect();
            for j in 0..ring.len() {
                b.link(ring[j], ring[(j + 1) % ring.len()]);
            }
            for (j, &(_, arm, entry)) in splits.iter().enumerate() {
                if entry {
                    // Entry connector into the ring segment that starts here.
                    let from = *roads[arm].backward[0].last().unwrap_or(&0);
                    let c = connect_with(
                        &mut b,
                        from,
                        ring[j],
                        TurnDirection::None,
                        (arm_len, ring_arm),
                    );
                    b.lanes[c].minor = true;
                    b.lanes[c].traffic_control = false;
                } else {
                    // Exit connector from the ring segment that ends here.
                    let before = ring[(j + ring.len() - 1) % ring.len()];
                    let c = connect_with(
                        &mut b,
                        before,
                        roads[arm].forward[0][0],
                        TurnDirection::Right,
                        (ring_arm, arm_len),
                    );
                    b.lanes[c].traffic_control = false;
                }
            }
        }
        Family::OnRamp => {
            let n = 2;
            let len = rng.uniform(220.0, 280.0);
            let main = road(
                &mut b,
                &trace(o, 0.0, &[Piece::Straight(len)]),
                n,
                n,
                width,
                rng,
                f64::INFINITY,
            );
            // Join the rightmost forward lane at the start of a segment near the middle.
            let right = &main.forward[n - 1];
            let join = right[right.len() / 2];
            let target = b.lanes[join].points[0];
            let start = Point2::new(
                target.x - rng.uniform(70.0, 100.0),
                target.y - rng.uniform(20.0, 35.0),
            );
            let approach_len = 50.0;
            let h = deg(rng.uniform(12.0, 25.0));
            let approach = resample(
                &trace(
                    Point2::new(
                        start.x - approach_len * h.cos(),
                        start.y - approach_len * h.sin(),
                    ),
                    h,
                    &[Piece::Straight(approach_len)],
                ),
                POINT_SPACING_M,
            );
            let a = b.add(approach, false);
            let ramp = b.add(bezier(start, h, target, 0.0), true);
            b.link(a, ramp);
            b.link(ramp, join);
            b.lanes[ramp].minor = true;
        }
    }
    // Place the network in its city frame.
    let angle = rng.uniform(0.0, std::f64::consts::TAU);
    let cs = (angle.cos(), angle.sin());
    let shift = Point2::new(rng.uniform(-5000.0, 5000.0), rng.uniform(-5000.0, 5000.0));
    for lane in &mut b.lanes {
        for p in &mut lane.points {
            let q = rotate(*p, cs);
            *p = Point2::new(q.x + shift.x, q.y + shift.y);
        }
    }
    Network {
        family,
        lanes: b.lanes,
        lane_width_m: width,
    }
}
