//! Exact, fast Cartesian ↔ Frenét transform along a polyline reference path.
//!
//! A [`ReferencePath`] is built once from a lane centerline (city frame, metres,
//! driving order). It then maps city points to Frenét coordinates `(s, d)`:
//! `s` is the arc length from the path's first vertex, `d` the signed lateral
//! offset, **positive to the left of the driving direction**. The inverse maps
//! `(s, d)` back to the city frame, exactly (to floating-point rounding) for
//! every point the forward transform reports as not [`Status::Ambiguous`].
//!
//! # The joint model
//!
//! A polyline has no normal at its vertices. Like the paper, we use the angle
//! bisector of the two adjacent segment normals as the normal at each interior
//! vertex (the plain segment normal at both end vertices). Unlike the paper, which
//! snaps points in the wedge outside a convex joint to the vertex (and so cannot
//! invert them), we *interpolate* the normal along each segment between its two
//! vertex bisectors, as CommonRoad's curvilinear coordinate system does. In the
//! local frame of segment `i` (origin `p_i`, unit tangent `t_i`, left normal `n_i`,
//! length `L_i`), with the vertex normals scaled to unit `n_i` component,
//! `m(λ) = (α_i + λ(β_i − α_i), 1)`, a point with Frenét coordinates
//! `s = S_i + λ L_i`, `d` is
//!
//! ```text
//! u = λ L_i + d (α_i + λ (β_i − α_i)),   v = d        (λ ∈ [0, 1])
//! ```
//!
//! so `d` is exactly the signed distance to the segment's line, and the forward
//! transform is closed form: `λ = (u − v α_i) / (L_i + v (β_i − α_i))`.
//!
//! * Valid domain of segment `i`: `L_i + d (β_i − α_i) > 0`, i.e. `d` short of the
//!   point where the two bisector rays of the segment cross (its local centre of
//!   curvature) on the concave side; unbounded on the convex side.
//! * The regions of consecutive segments share their bisector rays, so the wedge
//!   outside a convex joint is covered without gaps: `s` is continuous and
//!   non-decreasing as a point sweeps through it, and every point in it inverts
//!   exactly.
//! * Beyond the ends the first and last segments are extended as straight lines
//!   (`s < 0`, [`Status::BeforeStart`]; `s > length`, [`Status::AfterEnd`]).
//! * Where several parts of the path contain a point, the one with the smallest
//!   `|d|` wins (ties: smaller `s`, then earlier part); a point equidistant from
//!   two distant parts, at a local centre of curvature, or inside no region at all
//!   is [`Status::Ambiguous`] (the last case falls back to the orthogonal
//!   projection onto the nearest point, which does not invert).
//!
//! `s` differs from a plain orthogonal projection by at most `|d| · |tan(tilt)|`,
//! where the tilt is the interpolated normal's angle to the segment normal (half
//! the turn angle at a vertex); `frenetshift bench frenet` measures it.
//!
//! Headings and velocities are rotated by the frame's tangent angle at `s`: the
//! direction perpendicular to the interpolated normal, continuous along the path.
//!
//! # Example
//!
//! ```
//! use frenet::{Point2, ReferencePath, Status};
//!
//! // 20 m going north, then 10 m going east (a right turn at (0, 20)).
//! let path = ReferencePath::new(&[
//!     Point2::new(0.0, 0.0),
//!     Point2::new(0.0, 10.0),
//!     Point2::new(0.0, 20.0),
//!     Point2::new(10.0, 20.0),
//! ])?;
//! assert_eq!(path.length_m(), 30.0);
//!
//! let f = path.to_frenet(Point2::new(-1.0, 5.0))?; // 1 m left of the first segment
//! assert_eq!((f.s, f.d, f.status), (5.0, 1.0, Status::Interior));
//!
//! // Points in the wedge outside the corner invert exactly too.
//! let corner = Point2::new(-3.0, 22.0);
//! let f = path.to_frenet(corner)?;
//! let back = path.to_city(f.s, f.d)?;
//! assert!(back.distance(corner) < 1e-12);
//! # Ok::<(), frenet::FrenetError>(())
//! ```

mod error;
mod path;
pub mod workload;

pub use error::FrenetError;
pub use path::{
    FrenetSweep, MAX_ABS_COORD_M, MAX_TURN_DEG, MIN_SEGMENT_M, ReferencePath, wrap_angle,
};

/// A point in a Cartesian frame (the city frame unless a name says otherwise), metres.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Point2 {
    /// x coordinate, metres.
    pub x: f64,
    /// y coordinate, metres.
    pub y: f64,
}

impl Point2 {
    /// A point from its coordinates in metres.
    pub const fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }

    /// Euclidean distance to `other`, metres.
    pub fn distance(self, other: Point2) -> f64 {
        (self.x - other.x).hypot(self.y - other.y)
    }

    /// Whether both coordinates are finite.
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
}

/// Where a point lies relative to the reference path.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Status {
    /// Inside the region of a path segment: `0 <= s <= length`.
    Interior,
    /// Behind the first vertex, on the extension of the first segment: `s < 0`.
    BeforeStart,
    /// Past the last vertex, on the extension of the last segment: `s > length`.
    AfterEnd,
    /// Not uniquely representable: equidistant from two distant parts of the path,
    /// at a local centre of curvature, or beyond the local radius of curvature of
    /// every part. `s` and `d` are still finite (from the best candidate, or from
    /// the orthogonal projection onto the nearest point), but need not invert.
    Ambiguous,
}

impl Status {
    /// A short lowercase name, as written in CSV output (`interior`, `before_start`,
    /// `after_end`, `ambiguous`).
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Interior => "interior",
            Status::BeforeStart => "before_start",
            Status::AfterEnd => "after_end",
            Status::Ambiguous => "ambiguous",
        }
    }
}

/// A point in Frenét coordinates along a [`ReferencePath`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrenetPoint {
    /// Arc length from the path's first vertex, metres (negative before the start).
    pub s: f64,
    /// Signed lateral offset, metres, positive left of the driving direction.
    pub d: f64,
    /// Where the point lies; see [`Status`].
    pub status: Status,
}
