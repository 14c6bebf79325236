//! [`ReferencePath`]: construction, the forward transform (brute force and sweep),
//! the inverse, and headings/velocities. The joint model is described in the crate docs.

use std::f64::consts::FRAC_PI_2;

use crate::{FrenetError, FrenetPoint, Point2, Status};

/// Consecutive input vertices closer than this (metres) are merged: the later one is dropped.
pub const MIN_SEGMENT_M: f64 = 1e-6;
/// Largest accepted |x| or |y| (metres) of a vertex, point, `s` or `d`. Keeps every
/// intermediate value far from overflow, so no output can be infinite.
pub const MAX_ABS_COORD_M: f64 = 1e9;
/// A path that turns by this much or more at one vertex (degrees) is rejected as a cusp.
pub const MAX_TURN_DEG: f64 = 179.0;

/// Segment parameter tolerance at region boundaries (relative), so a point on a
/// shared bisector ray is never lost between two segments by rounding.
const LAMBDA_TOL: f64 = 1e-9;
/// A point whose Jacobian `(L + d (β − α)) / L` is below this sits at a local
/// centre of curvature: [`Status::Ambiguous`].
const SINGULAR_REL: f64 = 1e-6;
/// Two candidates whose `|d|` agree to this (relative, plus [`TIE_ABS_M`]) are equidistant.
const TIE_REL: f64 = 1e-9;
/// Absolute part of the equidistance tolerance, metres.
const TIE_ABS_M: f64 = 1e-9;
/// Equidistant candidates whose `s` differ by more than this (metres) are distant parts.
const DISTANT_S_M: f64 = 1e-6;
/// Safety margin (metres) added to the search radius of the sweep's verification.
const REACH_SAFETY_M: f64 = 1e-6;
/// How many segments the sweep walks from its hint before it gives up.
const WALK_STEPS: usize = 8;
/// Largest spread of tangent angles within one chunk (radians): every tangent is
/// within 45° of the chunk axis, so vertex projections on it strictly increase.
const CHUNK_SPREAD_RAD: f64 = FRAC_PI_2;

/// One polyline segment with everything the transforms need (64 bytes).
#[derive(Clone, Copy, Debug)]
struct Segment {
    /// Start vertex, city frame.
    ox: f64,
    oy: f64,
    /// Unit tangent.
    tx: f64,
    ty: f64,
    /// Length, metres.
    len: f64,
    /// Arc length at the start vertex, metres.
    s0: f64,
    /// Tangential tilt of the start-vertex normal, scaled to unit normal component (α).
    alpha: f64,
    /// β − α: change of tilt from the start to the end vertex.
    dtilt: f64,
}

/// Result of testing one segment's region.
enum Probe {
    /// The point lies in the region: its `s`, `d`, and whether it is singular.
    Hit { s: f64, d: f64, singular: bool },
    /// Before the start bisector ray.
    Before,
    /// After the end bisector ray.
    After,
    /// Beyond the crossing of the two bisector rays (concave side).
    Beyond,
}

impl Segment {
    /// Local coordinates `(u, v)` along the tangent and the left normal.
    #[inline(always)]
    fn local(&self, x: f64, y: f64) -> (f64, f64) {
        let dx = x - self.ox;
        let dy = y - self.oy;
        (dx * self.tx + dy * self.ty, dy * self.tx - dx * self.ty)
    }

    #[inline(always)]
    fn probe(&self, x: f64, y: f64) -> Probe {
        let (u, v) = self.local(x, y);
        let denom = self.len + v * self.dtilt;
        if denom <= 0.0 {
            return Probe::Beyond;
        }
        let num = u - v * self.alpha;
        if num < -LAMBDA_TOL * denom {
            return Probe::Before;
        }
        if num > (1.0 + LAMBDA_TOL) * denom {
            return Probe::After;
        }
        let lambda = (num / denom).clamp(0.0, 1.0);
        Probe::Hit {
            s: self.s0 + lambda * self.len,
            d: v,
            singular: denom < SINGULAR_REL * self.len,
        }
    }

    /// Largest length of the scaled normal `(tilt, 1)` on this segment.
    fn normal_scale(&self) -> f64 {
        let beta = self.alpha + self.dtilt;
        (1.0 + self.alpha.abs().max(beta.abs()).powi(2)).sqrt()
    }
}

/// A run of consecutive segments whose tangents all lie within 45° of `axis`.
#[derive(Clone, Copy, Debug)]
struct Chunk {
    /// First segment index.
    first: usize,
    /// One past the last segment index.
    end: usize,
    /// Origin of the projection axis (the chunk's first vertex).
    ox: f64,
    oy: f64,
    /// Unit projection axis.
    ux: f64,
    uy: f64,
    /// Bounding box of the chunk's vertices.
    min_x: f64,
    min_y: f64,
    max_x: f64,
    max_y: f64,
}

impl Chunk {
    #[inline(always)]
    fn box_distance_sq(&self, x: f64, y: f64) -> f64 {
        let dx = (self.min_x - x).max(x - self.max_x).max(0.0);
        let dy = (self.min_y - y).max(y - self.max_y).max(0.0);
        dx * dx + dy * dy
    }

    #[inline(always)]
    fn project(&self, x: f64, y: f64) -> f64 {
        (x - self.ox) * self.ux + (y - self.oy) * self.uy
    }
}

/// One candidate representation of a point.
#[derive(Clone, Copy, Debug)]
struct Candidate {
    abs_d: f64,
    s: f64,
    d: f64,
    /// 0: before-start extension; `j + 1`: segment `j`; `n + 1`: after-end extension.
    key: usize,
    singular: bool,
}

impl Candidate {
    /// The one total order both searches use: smaller `|d|`, then smaller `s`, then key.
    #[inline(always)]
    fn better_than(&self, other: &Candidate) -> bool {
        (self.abs_d, self.s, self.key) < (other.abs_d, other.s, other.key)
    }
}

/// The three best candidates seen so far, best first. The ambiguity rule reads only
/// candidates within the equidistance tolerance of the best, which both searches
/// are guaranteed to have seen, so both reach the same verdict.
struct Top3 {
    items: [Candidate; 3],
    len: usize,
}

impl Top3 {
    fn new() -> Self {
        let none = Candidate {
            abs_d: 0.0,
            s: 0.0,
            d: 0.0,
            key: 0,
            singular: false,
        };
        Self {
            items: [none; 3],
            len: 0,
        }
    }

    #[inline(always)]
    fn push(&mut self, c: Candidate) {
        let mut pos = self.len.min(3);
        while pos > 0 && c.better_than(&self.items[pos - 1]) {
            pos -= 1;
        }
        if pos >= 3 {
            return;
        }
        let last = self.len.min(2);
        let mut k = last;
        while k > pos {
            self.items[k] = self.items[k - 1];
            k -= 1;
        }
        self.items[pos] = c;
        self.len = (self.len + 1).min(3);
    }

    fn best(&self) -> Option<&Candidate> {
        (self.len > 0).then_some(&self.items[0])
    }
}

/// A reference path: a validated polyline with precomputed arc length, tangents,
/// vertex bisector normals and a small acceleration structure.
///
/// Built once per lane sequence, then shared (it is `Send + Sync` and immutable).
/// See the crate docs for the coordinate model.
#[derive(Clone, Debug)]
pub struct ReferencePath {
    vertices: Vec<Point2>,
    segments: Vec<Segment>,
    /// Per segment: projections of its start and end vertex on its chunk's axis.
    projections: Vec<(f64, f64)>,
    chunks: Vec<Chunk>,
    length_m: f64,
    /// Largest normal scale over all segments: a point with offset `d` from a
    /// segment lies within `|d| * normal_scale_max` of it.
    normal_scale_max: f64,
}

#[inline(always)]
fn check_input(index: usize, a: f64, b: f64) -> Result<(), FrenetError> {
    if a.abs() <= MAX_ABS_COORD_M && b.abs() <= MAX_ABS_COORD_M {
        Ok(())
    } else {
        Err(FrenetError::BadInput { index, a, b })
    }
}

impl ReferencePath {
    /// Builds a path from a polyline in driving order (city frame, metres).
    ///
    /// Vertices closer than [`MIN_SEGMENT_M`] to the previous kept vertex are dropped.
    ///
    /// # Errors
    /// [`FrenetError::BadVertex`] for a non-finite or out-of-range vertex,
    /// [`FrenetError::TooFewPoints`] for fewer than two distinct vertices, and
    /// [`FrenetError::Cusp`] where the path turns back by [`MAX_TURN_DEG`] or more.
    ///
    /// ```
    /// use frenet::{FrenetError, Point2, ReferencePath};
    /// let p = Point2::new(1.0, 2.0);
    /// assert_eq!(
    ///     ReferencePath::new(&[p, p]).unwrap_err(),
    ///     FrenetError::TooFewPoints { distinct: 1 }
    /// );
    /// assert!(ReferencePath::new(&[p, Point2::new(f64::NAN, 0.0)]).is_err());
    /// ```
    pub fn new(points: &[Point2]) -> Result<Self, FrenetError> {
        let mut vertices: Vec<Point2> = Vec::with_capacity(points.len());
        let mut input_index: Vec<usize> = Vec::with_capacity(points.len());
        for (index, &p) in points.iter().enumerate() {
            if check_input(index, p.x, p.y).is_err() {
                return Err(FrenetError::BadVertex {
                    index,
                    x: p.x,
                    y: p.y,
                });
            }
            if vertices
                .last()
                .is_some_and(|&q| q.distance(p) < MIN_SEGMENT_M)
            {
                continue;
            }
            vertices.push(p);
            input_index.push(index);
        }
        if vertices.len() < 2 {
            return Err(FrenetError::TooFewPoints {
                distinct: vertices.len(),
            });
        }

        let n = vertices.len() - 1;
        let mut segments = Vec::with_capacity(n);
        let mut s0 = 0.0;
        for w in vertices.windows(2) {
            let len = w[0].distance(w[1]);
            segments.push(Segment {
                ox: w[0].x,
                oy: w[0].y,
                tx: (w[1].x - w[0].x) / len,
                ty: (w[1].y - w[0].y) / len,
                len,
                s0,
                alpha: 0.0,
                dtilt: 0.0,
            });
            s0 += len;
        }
        let length_m = s0;

        // Signed turn angle at each interior vertex k (between segments k-1 and k).
        let cos_limit = MAX_TURN_DEG.to_radians().cos();
        let mut turns = vec![0.0; n];
        for k in 1..n {
            let (a, b) = (&segments[k - 1], &segments[k]);
            let cos = a.tx * b.tx + a.ty * b.ty;
            let sin = a.tx * b.ty - a.ty * b.tx;
            if cos <= cos_limit {
                return Err(FrenetError::Cusp {
                    index: input_index[k],
                    turn_deg: sin.atan2(cos).abs().to_degrees(),
                    limit_deg: MAX_TURN_DEG,
                });
            }
            turns[k] = sin.atan2(cos);
        }
        // Bisector normal at vertex k, with the counter-clockwise turn angle θ there:
        // n_k rotated by -θ/2, which is n_{k-1} rotated by +θ/2. In segment k's
        // (t, n) frame that is (sin θ/2, cos θ/2): tilt +tan(θ/2) at its start; in
        // segment k-1's frame (-sin θ/2, cos θ/2): tilt -tan(θ/2) at its end.
        // End vertices use the plain segment normal (tilt 0).
        for k in 1..n {
            let tilt = (turns[k] / 2.0).tan();
            segments[k].alpha = tilt;
            segments[k - 1].dtilt = -tilt - segments[k - 1].alpha;
        }
        if let Some(last) = segments.last_mut() {
            last.dtilt = -last.alpha;
        }
        let normal_scale_max = segments
            .iter()
            .map(Segment::normal_scale)
            .fold(1.0, f64::max);

        let (chunks, projections) = build_chunks(&vertices, &segments, &turns);
        Ok(Self {
            vertices,
            segments,
            projections,
            chunks,
            length_m,
            normal_scale_max,
        })
    }

    /// Total arc length, metres.
    pub fn length_m(&self) -> f64 {
        self.length_m
    }

    /// The kept (distinct) vertices, city frame.
    pub fn vertices(&self) -> &[Point2] {
        &self.vertices
    }

    /// Number of segments (kept vertices − 1).
    pub fn segment_count(&self) -> usize {
        self.segments.len()
    }

    /// Arc length (metres) at each kept vertex, starting with 0.
    pub fn vertex_s_m(&self) -> impl Iterator<Item = f64> + '_ {
        self.segments
            .iter()
            .map(|g| g.s0)
            .chain(std::iter::once(self.length_m))
    }

    /// City → Frenét for one point, with no prior knowledge of where it lies.
    ///
    /// Gives exactly the result of [`Self::to_frenet_brute_force`], faster.
    ///
    /// # Errors
    /// [`FrenetError::BadInput`] if the point is not finite or out of range.
    pub fn to_frenet(&self, p: Point2) -> Result<FrenetPoint, FrenetError> {
        check_input(0, p.x, p.y)?;
        Ok(self.locate(p, None).0)
    }

    /// City → Frenét by evaluating every segment: the test oracle for the sweep.
    ///
    /// # Errors
    /// [`FrenetError::BadInput`] if the point is not finite or out of range.
    pub fn to_frenet_brute_force(&self, p: Point2) -> Result<FrenetPoint, FrenetError> {
        check_input(0, p.x, p.y)?;
        Ok(self.brute_force(p).0)
    }

    /// City → Frenét for a whole trajectory with the monotone sweep.
    ///
    /// # Errors
    /// [`FrenetError::BadInput`] naming the first bad point's index.
    ///
    /// ```
    /// use frenet::{Point2, ReferencePath};
    /// let path = ReferencePath::new(&[Point2::new(0.0, 0.0), Point2::new(100.0, 0.0)])?;
    /// let track: Vec<Point2> = (0..5).map(|k| Point2::new(10.0 * k as f64, -1.5)).collect();
    /// let f = path.to_frenet_trajectory(&track)?;
    /// assert_eq!(f[4].s, 40.0);
    /// assert_eq!(f[4].d, -1.5); // right of the driving direction
    /// # Ok::<(), frenet::FrenetError>(())
    /// ```
    pub fn to_frenet_trajectory(&self, points: &[Point2]) -> Result<Vec<FrenetPoint>, FrenetError> {
        let mut out = Vec::with_capacity(points.len());
        self.to_frenet_into(points, &mut out)?;
        Ok(out)
    }

    /// Like [`Self::to_frenet_trajectory`], appending to `out` (no allocation when
    /// `out` has room). On error `out` keeps the points before the bad one.
    ///
    /// # Errors
    /// [`FrenetError::BadInput`] naming the first bad point's index.
    pub fn to_frenet_into(
        &self,
        points: &[Point2],
        out: &mut Vec<FrenetPoint>,
    ) -> Result<(), FrenetError> {
        let mut sweep = self.sweep();
        out.reserve(points.len());
        for (index, &p) in points.iter().enumerate() {
            check_input(index, p.x, p.y)?;
            out.push(sweep.step_forward(p));
        }
        Ok(())
    }

    /// Frenét → city for one coordinate pair (`s`, `d` in metres).
    ///
    /// # Errors
    /// [`FrenetError::BadInput`] if `s` or `d` is not finite or out of range.
    pub fn to_city(&self, s: f64, d: f64) -> Result<Point2, FrenetError> {
        check_input(0, s, d)?;
        Ok(self.point_at(self.segment_at(s), s, d))
    }

    /// Frenét → city for a trajectory of `(s, d)` pairs, walking from the previous segment.
    ///
    /// # Errors
    /// [`FrenetError::BadInput`] naming the first bad pair's index.
    pub fn to_city_trajectory(&self, sd: &[(f64, f64)]) -> Result<Vec<Point2>, FrenetError> {
        let mut out = Vec::with_capacity(sd.len());
        self.to_city_into(sd, &mut out)?;
        Ok(out)
    }

    /// Like [`Self::to_city_trajectory`], appending to `out`.
    ///
    /// # Errors
    /// [`FrenetError::BadInput`] naming the first bad pair's index.
    pub fn to_city_into(
        &self,
        sd: &[(f64, f64)],
        out: &mut Vec<Point2>,
    ) -> Result<(), FrenetError> {
        let mut sweep = self.sweep();
        out.reserve(sd.len());
        for (index, &(s, d)) in sd.iter().enumerate() {
            check_input(index, s, d)?;
            out.push(sweep.step_inverse(s, d));
        }
        Ok(())
    }

    /// A stateful transformer that remembers where the previous point was, for
    /// transforming the consecutive points of a trajectory one at a time.
    pub fn sweep(&self) -> FrenetSweep<'_> {
        FrenetSweep {
            path: self,
            forward_hint: None,
            inverse_hint: None,
        }
    }

    /// Orthogonal projection onto the nearest point of the polyline (no extension):
    /// `(s, d)` with `d` the signed Euclidean distance. The classic baseline, which
    /// is not invertible in the wedges; used here for comparison and as the
    /// fallback of [`Status::Ambiguous`] points that lie in no region.
    ///
    /// # Errors
    /// [`FrenetError::BadInput`] if the point is not finite or out of range.
    pub fn orthogonal_projection(&self, p: Point2) -> Result<(f64, f64), FrenetError> {
        check_input(0, p.x, p.y)?;
        Ok(self.nearest_point(p))
    }

    /// The inverse of [`Self::orthogonal_projection`] where it has one: the point
    /// at arc length `s` on the polyline (clamped to it) moved by `d` along that
    /// segment's own left normal. Not exact in the wedges, where orthogonal
    /// projection maps many points to one.
    ///
    /// # Errors
    /// [`FrenetError::BadInput`] if `s` or `d` is not finite or out of range.
    pub fn orthogonal_to_city(&self, s: f64, d: f64) -> Result<Point2, FrenetError> {
        check_input(0, s, d)?;
        let s = s.clamp(0.0, self.length_m);
        let g = &self.segments[self.segment_at(s)];
        let u = s - g.s0;
        Ok(Point2::new(
            g.ox + u * g.tx - d * g.ty,
            g.oy + u * g.ty + d * g.tx,
        ))
    }

    fn nearest_point(&self, p: Point2) -> (f64, f64) {
        let mut best = (f64::INFINITY, 0.0, 0.0);
        for g in &self.segments {
            let (u, v) = g.local(p.x, p.y);
            let foot = u.clamp(0.0, g.len);
            let dist_sq = (u - foot) * (u - foot) + v * v;
            if dist_sq < best.0 {
                best = (dist_sq, g.s0 + foot, if v < 0.0 { -1.0 } else { 1.0 });
            }
        }
        (best.1, best.2 * best.0.sqrt())
    }

    /// Angle (radians, city frame, counter-clockwise from +x) of the frame's tangent
    /// at arc length `s_m`: perpendicular to the interpolated normal, continuous in `s`.
    ///
    /// Non-finite `s_m` is treated as 0.
    pub fn tangent_angle_at(&self, s_m: f64) -> f64 {
        let (c, s) = self.tangent_at(if s_m.is_finite() { s_m } else { 0.0 });
        s.atan2(c)
    }

    /// Heading relative to the path (radians, in (−π, π]) at arc length `s_m`,
    /// from a city-frame heading. Non-finite inputs are treated as 0.
    pub fn heading_to_frenet(&self, s_m: f64, heading_city_rad: f64) -> f64 {
        wrap_angle(finite_or_zero(heading_city_rad) - self.tangent_angle_at(s_m))
    }

    /// City-frame heading (radians, in (−π, π]) from a heading relative to the path
    /// at arc length `s_m`. Non-finite inputs are treated as 0.
    pub fn heading_to_city(&self, s_m: f64, heading_frenet_rad: f64) -> f64 {
        wrap_angle(finite_or_zero(heading_frenet_rad) + self.tangent_angle_at(s_m))
    }

    /// City-frame velocity (m/s) rotated into the path frame at `s_m`:
    /// `(along the tangent, to the left)`. Non-finite inputs are treated as 0.
    pub fn velocity_to_frenet(&self, s_m: f64, v_city_mps: (f64, f64)) -> (f64, f64) {
        let (c, s) = self.tangent_at(finite_or_zero(s_m));
        let (vx, vy) = (finite_or_zero(v_city_mps.0), finite_or_zero(v_city_mps.1));
        (vx * c + vy * s, vy * c - vx * s)
    }

    /// Path-frame velocity `(along, left)` (m/s) at `s_m` rotated back to the city frame.
    /// Non-finite inputs are treated as 0.
    pub fn velocity_to_city(&self, s_m: f64, v_frenet_mps: (f64, f64)) -> (f64, f64) {
        let (c, s) = self.tangent_at(finite_or_zero(s_m));
        let (va, vl) = (
            finite_or_zero(v_frenet_mps.0),
            finite_or_zero(v_frenet_mps.1),
        );
        (va * c - vl * s, va * s + vl * c)
    }

    /// Unit tangent `(cos, sin)` of the frame at `s`.
    fn tangent_at(&self, s: f64) -> (f64, f64) {
        let s = s.clamp(-MAX_ABS_COORD_M, MAX_ABS_COORD_M);
        let g = &self.segments[self.segment_at(s)];
        let tilt = self.tilt_at(g, s);
        // Local direction (1, -tilt) in the (t, n) basis.
        let (x, y) = (g.tx + tilt * g.ty, g.ty - tilt * g.tx);
        let norm = x.hypot(y);
        (x / norm, y / norm)
    }

    #[inline(always)]
    fn tilt_at(&self, g: &Segment, s: f64) -> f64 {
        if s < 0.0 || s > self.length_m {
            0.0
        } else {
            g.alpha + ((s - g.s0) / g.len) * g.dtilt
        }
    }

    /// Largest segment index `i` with `S_i <= s`, clamped to the valid range.
    #[inline]
    fn segment_at(&self, s: f64) -> usize {
        self.segments[1..].partition_point(|g| g.s0 <= s)
    }

    #[inline(always)]
    fn point_at(&self, i: usize, s: f64, d: f64) -> Point2 {
        let g = &self.segments[i];
        let u = (s - g.s0) + d * self.tilt_at(g, s);
        Point2::new(g.ox + u * g.tx - d * g.ty, g.oy + u * g.ty + d * g.tx)
    }

    #[inline(always)]
    fn push_extensions(&self, p: Point2, top: &mut Top3) {
        let first = &self.segments[0];
        let (u, v) = first.local(p.x, p.y);
        if u < 0.0 {
            top.push(Candidate {
                abs_d: v.abs(),
                s: u,
                d: v,
                key: 0,
                singular: false,
            });
        }
        let n = self.segments.len();
        let last = &self.segments[n - 1];
        let (u, v) = last.local(p.x, p.y);
        if u > last.len {
            top.push(Candidate {
                abs_d: v.abs(),
                s: last.s0 + u,
                d: v,
                key: n + 1,
                singular: false,
            });
        }
    }

    /// Probes segment `j`; pushes a hit. Returns the probe's verdict for walking.
    #[inline(always)]
    fn probe_push(&self, j: usize, p: Point2, top: &mut Top3) -> Probe {
        let probe = self.segments[j].probe(p.x, p.y);
        if let Probe::Hit { s, d, singular } = probe {
            top.push(Candidate {
                abs_d: d.abs(),
                s,
                d,
                key: j + 1,
                singular,
            });
        }
        probe
    }

    fn brute_force(&self, p: Point2) -> (FrenetPoint, usize) {
        let mut top = Top3::new();
        self.push_extensions(p, &mut top);
        for j in 0..self.segments.len() {
            self.probe_push(j, p, &mut top);
        }
        self.finish(&top, p)
    }

    /// The sweep: walk from `hint` (or a guess from the chunks), then verify that
    /// no unvisited segment can hold a better or equidistant candidate; falls back
    /// to the brute force when the walk finds nothing. Same result as the brute force.
    fn locate(&self, p: Point2, hint: Option<usize>) -> (FrenetPoint, usize) {
        let start = hint.unwrap_or_else(|| self.initial_guess(p));
        let mut top = Top3::new();
        let hit = self.walk(p, start, &mut top);
        self.push_extensions(p, &mut top);
        let Some(best) = top.best() else {
            return self.brute_force(p);
        };
        let reach =
            (best.abs_d * (1.0 + TIE_REL) + TIE_ABS_M) * self.normal_scale_max + REACH_SAFETY_M;
        self.verify(p, hit, reach, &mut top);
        self.finish(&top, p)
    }

    fn walk(&self, p: Point2, start: usize, top: &mut Top3) -> Option<usize> {
        let last = self.segments.len() - 1;
        let mut i = start.min(last);
        for _ in 0..WALK_STEPS {
            match self.probe_push(i, p, top) {
                Probe::Hit { .. } => return Some(i),
                Probe::Before if i > 0 => i -= 1,
                Probe::After if i < last => i += 1,
                _ => return None,
            }
        }
        None
    }

    /// A starting segment for a point with no hint: the chunk nearest to it, and in
    /// it the segment whose projection interval holds the point's projection.
    fn initial_guess(&self, p: Point2) -> usize {
        let mut best = (f64::INFINITY, 0);
        for (k, c) in self.chunks.iter().enumerate() {
            let dist = c.box_distance_sq(p.x, p.y);
            if dist < best.0 {
                best = (dist, k);
            }
        }
        let c = &self.chunks[best.1];
        let q = c.project(p.x, p.y);
        let offset = self.projections[c.first..c.end].partition_point(|pr| pr.1 < q);
        (c.first + offset).min(c.end - 1)
    }

    /// Probes every segment that could lie within `reach` of `p`, except `hit`.
    fn verify(&self, p: Point2, hit: Option<usize>, reach: f64, top: &mut Top3) {
        let reach_sq = reach * reach;
        for c in &self.chunks {
            if c.box_distance_sq(p.x, p.y) > reach_sq {
                continue;
            }
            let q = c.project(p.x, p.y);
            let (lo, hi) = (q - reach, q + reach);
            match hit {
                Some(i) if c.first <= i && i < c.end => {
                    // Projections increase along the chunk: the segments within
                    // reach form one index range; scanning outwards from `i` with
                    // these stop rules covers it wherever `i` lies.
                    let mut j = i + 1;
                    while j < c.end && self.projections[j].0 <= hi {
                        self.probe_push(j, p, top);
                        j += 1;
                    }
                    let mut j = i;
                    while j > c.first && self.projections[j - 1].1 >= lo {
                        j -= 1;
                        self.probe_push(j, p, top);
                    }
                }
                _ => {
                    let from =
                        c.first + self.projections[c.first..c.end].partition_point(|pr| pr.1 < lo);
                    for j in from..c.end {
                        if self.projections[j].0 > hi {
                            break;
                        }
                        if hit != Some(j) {
                            self.probe_push(j, p, top);
                        }
                    }
                }
            }
        }
    }

    /// Turns the best candidates into a point and status; also returns the segment
    /// to start the next search from.
    fn finish(&self, top: &Top3, p: Point2) -> (FrenetPoint, usize) {
        let n = self.segments.len();
        let Some(best) = top.best() else {
            // In no region at all: beyond the local radius of curvature everywhere.
            let (s, d) = self.nearest_point(p);
            let point = FrenetPoint {
                s,
                d,
                status: Status::Ambiguous,
            };
            return (point, self.segment_at(s));
        };
        let tie = best.abs_d * (1.0 + TIE_REL) + TIE_ABS_M;
        let equidistant_elsewhere = top.items[1..top.len]
            .iter()
            .any(|c| c.abs_d <= tie && (c.s - best.s).abs() > DISTANT_S_M);
        let status = if best.singular || equidistant_elsewhere {
            Status::Ambiguous
        } else if best.key == 0 {
            Status::BeforeStart
        } else if best.key == n + 1 {
            Status::AfterEnd
        } else {
            Status::Interior
        };
        let segment = best.key.clamp(1, n) - 1;
        (
            FrenetPoint {
                s: best.s,
                d: best.d,
                status,
            },
            segment,
        )
    }
}

/// Splits the segments into chunks whose tangents spread by at most
/// [`CHUNK_SPREAD_RAD`], and projects each segment's end vertices on its chunk axis.
fn build_chunks(
    vertices: &[Point2],
    segments: &[Segment],
    turns: &[f64],
) -> (Vec<Chunk>, Vec<(f64, f64)>) {
    let n = segments.len();
    let mut chunks = Vec::new();
    let mut projections = vec![(0.0, 0.0); n];
    let mut first = 0;
    while first < n {
        let (mut cum, mut lo, mut hi) = (0.0_f64, 0.0_f64, 0.0_f64);
        let mut end = first + 1;
        while end < n {
            let next = cum + turns[end];
            if next.max(hi) - next.min(lo) > CHUNK_SPREAD_RAD {
                break;
            }
            cum = next;
            lo = lo.min(next);
            hi = hi.max(next);
            end += 1;
        }
        let g = &segments[first];
        let mid = (lo + hi) / 2.0;
        let (c, s) = (mid.cos(), mid.sin());
        let (ux, uy) = (g.tx * c - g.ty * s, g.tx * s + g.ty * c);
        let o = vertices[first];
        let mut chunk = Chunk {
            first,
            end,
            ox: o.x,
            oy: o.y,
            ux,
            uy,
            min_x: o.x,
            min_y: o.y,
            max_x: o.x,
            max_y: o.y,
        };
        for v in &vertices[first..=end] {
            chunk.min_x = chunk.min_x.min(v.x);
            chunk.min_y = chunk.min_y.min(v.y);
            chunk.max_x = chunk.max_x.max(v.x);
            chunk.max_y = chunk.max_y.max(v.y);
        }
        for j in first..end {
            let (a, b) = (vertices[j], vertices[j + 1]);
            projections[j] = (chunk.project(a.x, a.y), chunk.project(b.x, b.y));
        }
        chunks.push(chunk);
        first = end;
    }
    (chunks, projections)
}

fn finite_or_zero(x: f64) -> f64 {
    if x.is_finite() { x } else { 0.0 }
}

/// Wraps an angle (radians) into (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let w = a.sin().atan2(a.cos());
    if w <= -std::f64::consts::PI {
        std::f64::consts::PI
    } else {
        w
    }
}

/// Transforms consecutive points of one trajectory, starting each search where the
/// previous point was found (see [`ReferencePath::sweep`]). Results are identical to
/// the single-point transforms; only faster.
#[derive(Clone, Debug)]
pub struct FrenetSweep<'a> {
    path: &'a ReferencePath,
    forward_hint: Option<usize>,
    inverse_hint: Option<usize>,
}

impl FrenetSweep<'_> {
    /// City → Frenét for the next point.
    ///
    /// # Errors
    /// [`FrenetError::BadInput`] if the point is not finite or out of range.
    pub fn to_frenet(&mut self, p: Point2) -> Result<FrenetPoint, FrenetError> {
        check_input(0, p.x, p.y)?;
        Ok(self.step_forward(p))
    }

    /// Frenét → city for the next `(s, d)`.
    ///
    /// # Errors
    /// [`FrenetError::BadInput`] if `s` or `d` is not finite or out of range.
    pub fn to_city(&mut self, s: f64, d: f64) -> Result<Point2, FrenetError> {
        check_input(0, s, d)?;
        Ok(self.step_inverse(s, d))
    }

    /// Forgets the previous points (start of a new trajectory).
    pub fn reset(&mut self) {
        self.forward_hint = None;
        self.inverse_hint = None;
    }

    #[inline(always)]
    fn step_forward(&mut self, p: Point2) -> FrenetPoint {
        let (point, segment) = self.path.locate(p, self.forward_hint);
        self.forward_hint = Some(segment);
        point
    }

    #[inline(always)]
    fn step_inverse(&mut self, s: f64, d: f64) -> Point2 {
        let path = self.path;
        let i = match self.inverse_hint {
            None => path.segment_at(s),
            Some(hint) => walk_to_segment(&path.segments, hint, s),
        };
        self.inverse_hint = Some(i);
        path.point_at(i, s, d)
    }
}

/// The same segment as [`ReferencePath::segment_at`], found by walking from `hint`.
#[inline(always)]
fn walk_to_segment(segments: &[Segment], hint: usize, s: f64) -> usize {
    let n = segments.len();
    let mut i = hint.min(n - 1);
    for _ in 0..WALK_STEPS {
        if i + 1 < n && segments[i + 1].s0 <= s {
            i += 1;
        } else if i > 0 && segments[i].s0 > s {
            i -= 1;
        } else {
            return i;
        }
    }
    segments[1..].partition_point(|g| g.s0 <= s)
}
