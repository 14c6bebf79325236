//! The crate's one error type.

/// Why a reference path could not be built or a coordinate could not be transformed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FrenetError {
    /// The polyline has fewer than two distinct vertices (after dropping
    /// vertices closer than [`crate::MIN_SEGMENT_M`] to their predecessor).
    #[error("reference path needs at least 2 distinct points, got {distinct}")]
    TooFewPoints {
        /// How many distinct vertices remained.
        distinct: usize,
    },
    /// A vertex of the polyline is NaN or infinite, or farther than
    /// [`crate::MAX_ABS_COORD_M`] from the origin in x or y.
    #[error("reference path vertex {index} is not a finite coordinate within ±1e9 m: ({x}, {y})")]
    BadVertex {
        /// Index of the vertex in the input slice.
        index: usize,
        /// Its x coordinate.
        x: f64,
        /// Its y coordinate.
        y: f64,
    },
    /// The path reverses direction at a vertex (turn of [`crate::MAX_TURN_DEG`] or
    /// more), where no normal bisector exists.
    #[error(
        "reference path turns back by {turn_deg:.3}° at input vertex {index} (limit {limit_deg}°)"
    )]
    Cusp {
        /// Index of the vertex in the input slice.
        index: usize,
        /// The absolute turn angle there, degrees.
        turn_deg: f64,
        /// The limit, degrees.
        limit_deg: f64,
    },
    /// A point or Frenét coordinate given to a transform is NaN, infinite, or
    /// farther than [`crate::MAX_ABS_COORD_M`] from zero.
    #[error("input {index} is not a finite coordinate within ±1e9 m: ({a}, {b})")]
    BadInput {
        /// Index of the input in the batch (0 for a single point).
        index: usize,
        /// First coordinate (x or s).
        a: f64,
        /// Second coordinate (y or d).
        b: f64,
    },
}
