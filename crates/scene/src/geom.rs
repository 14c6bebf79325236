//! Small polyline helpers used by the readers.

use frenet::Point2;

/// Total length of a polyline, metres.
pub(crate) fn polyline_length(points: &[Point2]) -> f64 {
    points.windows(2).map(|w| w[0].distance(w[1])).sum()
}

/// Resamples a polyline to `n` points equally spaced in arc length (`n >= 2`), keeping
/// both ends. A polyline of zero length gives `n` copies of its first point; an
/// empty one gives an empty vector.
///
/// ```
/// use scene::{resample_by_arc_length, Point2};
/// let r = resample_by_arc_length(&[Point2::new(0.0, 0.0), Point2::new(4.0, 0.0)], 5);
/// assert_eq!(r[1], Point2::new(1.0, 0.0));
/// assert_eq!(r.len(), 5);
/// ```
pub fn resample_by_arc_length(points: &[Point2], n: usize) -> Vec<Point2> {
    let n = n.max(2);
    let Some(&first) = points.first() else {
        return Vec::new();
    };
    let total = polyline_length(points);
    if points.len() < 2 || total <= 0.0 {
        return vec![first; n];
    }
    let mut out = Vec::with_capacity(n);
    let mut seg = 0;
    let mut seg_start = 0.0;
    for k in 0..n {
        let target = total * k as f64 / (n - 1) as f64;
        loop {
            let len = points[seg].distance(points[seg + 1]);
            if seg_start + len >= target || seg + 2 == points.len() {
                let t = if len > 0.0 {
                    ((target - seg_start) / len).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let (a, b) = (points[seg], points[seg + 1]);
                out.push(Point2::new(a.x + t * (b.x - a.x), a.y + t * (b.y - a.y)));
                break;
            }
            seg_start += len;
            seg += 1;
        }
    }
    out[n - 1] = points[points.len() - 1];
    out
}

/// The centerline between two lane boundaries given in driving order: both are
/// resampled to the same number of points by arc length (the larger of their point
/// counts, at least 2), then averaged pointwise.
pub fn midline(left: &[Point2], right: &[Point2]) -> Vec<Point2> {
    let n = left.len().max(right.len()).max(2);
    let (l, r) = (
        resample_by_arc_length(left, n),
        resample_by_arc_length(right, n),
    );
    l.iter()
        .zip(&r)
        .map(|(a, b)| Point2::new(0.5 * (a.x + b.x), 0.5 * (a.y + b.y)))
        .collect()
}

/// Distance from `p` to a polyline (clamped projection on each segment), metres.
/// A single point is its own polyline; an empty one is infinitely far.
pub(crate) fn distance_to_polyline(p: Point2, line: &[Point2]) -> f64 {
    match line {
        [] => f64::INFINITY,
        [q] => p.distance(*q),
        _ => line
            .windows(2)
            .map(|w| distance_to_segment(p, w[0], w[1]))
            .fold(f64::INFINITY, f64::min),
    }
}

/// Distance from `p` to the segment `a`–`b` (clamped projection), metres.
pub fn distance_to_segment(p: Point2, a: Point2, b: Point2) -> f64 {
    let (ex, ey) = (b.x - a.x, b.y - a.y);
    let len_sq = ex * ex + ey * ey;
    let t = if len_sq > 0.0 {
        (((p.x - a.x) * ex + (p.y - a.y) * ey) / len_sq).clamp(0.0, 1.0)
    } else {
        0.0
    };
    p.distance(Point2::new(a.x + t * ex, a.y + t * ey))
}

/// Whether the segment `a`–`b` meets the axis-aligned box `[min, max]` (Liang–Barsky).
pub(crate) fn segment_meets_box(a: Point2, b: Point2, min: Point2, max: Point2) -> bool {
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    for (p, q) in [
        (-dx, a.x - min.x),
        (dx, max.x - a.x),
        (-dy, a.y - min.y),
        (dy, max.y - a.y),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return false;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
            if t0 > t1 {
                return false;
            }
        }
    }
    true
}
