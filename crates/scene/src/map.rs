//! [`LaneMap`]: lanes, the directed lane graph (links resolved to indices), and a
//! spatial index over lane centerlines.

use std::collections::HashMap;

use frenet::Point2;
use rstar::primitives::{GeomWithData, Rectangle};
use rstar::{AABB, RTree};

use crate::geom::{distance_to_polyline, polyline_length, segment_meets_box};

/// Lane id as written in the dataset.
pub type LaneId = i64;

/// The turn a lane makes (Argoverse 1 `turn_direction`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum TurnDirection {
    /// No turn, or not known.
    #[default]
    None,
    /// A left turn.
    Left,
    /// A right turn.
    Right,
}

/// What uses a lane.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum LaneType {
    /// Cars and other vehicles.
    #[default]
    Vehicle,
    /// Bicycles.
    Bike,
    /// Buses.
    Bus,
}

/// A lane as read from a file: links are still dataset ids.
#[derive(Clone, Debug, PartialEq)]
pub struct RawLane {
    /// Lane id.
    pub id: LaneId,
    /// Centerline in driving order, city frame, metres (at least 2 points).
    pub centerline: Vec<Point2>,
    /// Left boundary in driving order, where the dataset has one.
    pub left_boundary: Option<Vec<Point2>>,
    /// Right boundary in driving order, where the dataset has one.
    pub right_boundary: Option<Vec<Point2>>,
    /// Lanes that lead into this one.
    pub predecessors: Vec<LaneId>,
    /// Lanes this one leads into.
    pub successors: Vec<LaneId>,
    /// Adjacent lane to the left with the same driving direction.
    pub left_neighbor: Option<LaneId>,
    /// Adjacent lane to the right with the same driving direction.
    pub right_neighbor: Option<LaneId>,
    /// Whether the lane lies inside an intersection.
    pub is_intersection: bool,
    /// The turn it makes.
    pub turn_direction: TurnDirection,
    /// Whether a traffic control (light, stop sign) governs it.
    pub has_traffic_control: bool,
    /// What uses it.
    pub lane_type: LaneType,
}

impl RawLane {
    /// A lane with the given id and centerline and no links or attributes.
    pub fn new(id: LaneId, centerline: Vec<Point2>) -> Self {
        Self {
            id,
            centerline,
            left_boundary: None,
            right_boundary: None,
            predecessors: Vec::new(),
            successors: Vec::new(),
            left_neighbor: None,
            right_neighbor: None,
            is_intersection: false,
            turn_direction: TurnDirection::None,
            has_traffic_control: false,
            lane_type: LaneType::Vehicle,
        }
    }
}

/// A lane in a [`LaneMap`]: links are indices into [`LaneMap::lanes`].
#[derive(Clone, Debug, PartialEq)]
pub struct Lane {
    /// Lane id as in the dataset.
    pub id: LaneId,
    /// Centerline in driving order, city frame, metres.
    pub centerline: Vec<Point2>,
    /// Left boundary, where known.
    pub left_boundary: Option<Vec<Point2>>,
    /// Right boundary, where known.
    pub right_boundary: Option<Vec<Point2>>,
    /// Indices of the lanes leading into this one (dangling ids dropped and reported).
    pub predecessors: Vec<usize>,
    /// Indices of the lanes this one leads into.
    pub successors: Vec<usize>,
    /// Index of the left neighbour.
    pub left_neighbor: Option<usize>,
    /// Index of the right neighbour.
    pub right_neighbor: Option<usize>,
    /// Whether the lane lies inside an intersection.
    pub is_intersection: bool,
    /// The turn it makes.
    pub turn_direction: TurnDirection,
    /// Whether a traffic control governs it.
    pub has_traffic_control: bool,
    /// What uses it.
    pub lane_type: LaneType,
    /// Centerline length, metres.
    pub length_m: f64,
}

/// A map element that is not a lane (a crosswalk, a walkway, a stop line, a
/// traffic light, a parking area, ...): kept for drawing and for models that use
/// it, never routed on.
#[derive(Clone, Debug, PartialEq)]
pub struct MapFeature {
    /// Id in the dataset (the Lanelet2 relation or way id, the CommonRoad lanelet id).
    pub id: i64,
    /// What it is, as the dataset names it (`crosswalk`, `walkway`, `stop_line`, ...).
    pub kind: String,
    /// Its outline (`closed`) or line, city frame, metres.
    pub points: Vec<Point2>,
    /// Whether `points` is a closed polygon (an area) rather than a line.
    pub closed: bool,
}

/// A link to a lane id that is not in the map: reported, never followed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DanglingLink {
    /// The lane holding the link.
    pub from: LaneId,
    /// Which link: `predecessor`, `successor`, `left_neighbor` or `right_neighbor`.
    pub relation: &'static str,
    /// The missing lane id.
    pub to: LaneId,
}

/// Why a lane map could not be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum MapError {
    /// Two lanes share an id.
    #[error("duplicate lane id {0}")]
    DuplicateLane(LaneId),
    /// A centerline has fewer than two points.
    #[error("lane {lane} has a centerline of {points} point(s), need at least 2")]
    TooFewPoints {
        /// The lane.
        lane: LaneId,
        /// Its point count.
        points: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("lane {0} has a non-finite coordinate")]
    NonFinite(LaneId),
}

type Entry = GeomWithData<Rectangle<[f64; 2]>, usize>;

/// The lanes of one city or scene, the lane graph, and a spatial index.
#[derive(Debug)]
pub struct LaneMap {
    city: String,
    lanes: Vec<Lane>,
    by_id: HashMap<LaneId, usize>,
    dangling: Vec<DanglingLink>,
    tree: RTree<Entry>,
    features: Vec<MapFeature>,
}

impl LaneMap {
    /// Builds a map: checks the lanes, resolves links to indices (recording
    /// dangling ones), and indexes the centerlines.
    ///
    /// # Errors
    /// A duplicate id, a centerline of fewer than two points, or a non-finite coordinate.
    pub fn new(city: impl Into<String>, raw: Vec<RawLane>) -> Result<Self, MapError> {
        let mut by_id = HashMap::with_capacity(raw.len());
        for (i, lane) in raw.iter().enumerate() {
            if by_id.insert(lane.id, i).is_some() {
                return Err(MapError::DuplicateLane(lane.id));
            }
            if lane.centerline.len() < 2 {
                return Err(MapError::TooFewPoints {
                    lane: lane.id,
                    points: lane.centerline.len(),
                });
            }
            let boundaries = lane
                .left_boundary
                .iter()
                .chain(&lane.right_boundary)
                .flatten();
            if !lane
                .centerline
                .iter()
                .chain(boundaries)
                .all(|p| p.is_finite())
            {
                return Err(MapError::NonFinite(lane.id));
            }
        }
        let mut dangling = Vec::new();
        let mut resolve = |from: LaneId, relation: &'static str, to: LaneId| -> Option<usize> {
            let found = by_id.get(&to).copied();
            if found.is_none() {
                dangling.push(DanglingLink { from, relation, to });
            }
            found
        };
        let mut lanes = Vec::with_capacity(raw.len());
        for r in raw {
            let predecessors = r
                .predecessors
                .iter()
                .filter_map(|&to| resolve(r.id, "predecessor", to))
                .collect();
            let successors = r
                .successors
                .iter()
                .filter_map(|&to| resolve(r.id, "successor", to))
                .collect();
            let left_neighbor = r
                .left_neighbor
                .and_then(|to| resolve(r.id, "left_neighbor", to));
            let right_neighbor = r
                .right_neighbor
                .and_then(|to| resolve(r.id, "right_neighbor", to));
            lanes.push(Lane {
                id: r.id,
                length_m: polyline_length(&r.centerline),
                centerline: r.centerline,
                left_boundary: r.left_boundary,
                right_boundary: r.right_boundary,
                predecessors,
                successors,
                left_neighbor,
                right_neighbor,
                is_intersection: r.is_intersection,
                turn_direction: r.turn_direction,
                has_traffic_control: r.has_traffic_control,
                lane_type: r.lane_type,
            });
        }
        let entries: Vec<Entry> = lanes
            .iter()
            .enumerate()
            .map(|(i, lane)| {
                let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
                for p in &lane.centerline {
                    lo = [lo[0].min(p.x), lo[1].min(p.y)];
                    hi = [hi[0].max(p.x), hi[1].max(p.y)];
                }
                GeomWithData::new(Rectangle::from_corners(lo, hi), i)
            })
            .collect();
        Ok(Self {
            city: city.into(),
            lanes,
            by_id,
            dangling,
            tree: RTree::bulk_load(entries),
            features: Vec::new(),
        })
    }

    /// The same map with `features` (elements that are not lanes) attached.
    pub fn with_features(mut self, features: Vec<MapFeature>) -> Self {
        self.features = features;
        self
    }

    /// Elements that are not lanes (crosswalks, stop lines, ...), where the
    /// dataset has them.
    pub fn features(&self) -> &[MapFeature] {
        &self.features
    }

    /// Distance (metres) from `p` to the nearest lane centerline, searching out to
    /// `max_radius_m`; `None` when no lane is that close (or `p` is not finite).
    pub fn nearest_lane_distance(&self, p: Point2, max_radius_m: f64) -> Option<f64> {
        let mut radius = 8.0_f64.min(max_radius_m);
        loop {
            if let Some(&(_, d)) = self.lanes_within(p, radius).first() {
                return Some(d);
            }
            if radius >= max_radius_m {
                return None;
            }
            radius = (radius * 4.0).min(max_radius_m);
        }
    }

    /// The city or scene name.
    pub fn city(&self) -> &str {
        &self.city
    }

    /// All lanes; links in them are indices into this slice.
    pub fn lanes(&self) -> &[Lane] {
        &self.lanes
    }

    /// The lane at `index`.
    ///
    /// # Panics
    /// If `index` is out of range (indices come from this map).
    pub fn lane(&self, index: usize) -> &Lane {
        &self.lanes[index]
    }

    /// Number of lanes.
    pub fn len(&self) -> usize {
        self.lanes.len()
    }

    /// Whether the map has no lanes.
    pub fn is_empty(&self) -> bool {
        self.lanes.is_empty()
    }

    /// Index of the lane with dataset id `id`.
    pub fn index_of(&self, id: LaneId) -> Option<usize> {
        self.by_id.get(&id).copied()
    }

    /// Links to lane ids that are not in the map, in lane order.
    pub fn dangling_links(&self) -> &[DanglingLink] {
        &self.dangling
    }

    /// Lanes whose centerline passes within `radius_m` of `p`, with that distance
    /// (metres), nearest first (ties by index).
    pub fn lanes_within(&self, p: Point2, radius_m: f64) -> Vec<(usize, f64)> {
        if radius_m.is_nan() || radius_m < 0.0 || !p.is_finite() {
            return Vec::new();
        }
        let envelope = AABB::from_corners(
            [p.x - radius_m, p.y - radius_m],
            [p.x + radius_m, p.y + radius_m],
        );
        let mut out: Vec<(usize, f64)> = self
            .tree
            .locate_in_envelope_intersecting(&envelope)
            .filter_map(|e| {
                let d = distance_to_polyline(p, &self.lanes[e.data].centerline);
                (d <= radius_m).then_some((e.data, d))
            })
            .collect();
        out.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        out
    }

    /// Lanes whose centerline meets the axis-aligned box `[min, max]`, by index.
    pub fn lanes_in_box(&self, min: Point2, max: Point2) -> Vec<usize> {
        if !(min.x <= max.x && min.y <= max.y) {
            return Vec::new();
        }
        let envelope = AABB::from_corners([min.x, min.y], [max.x, max.y]);
        let mut out: Vec<usize> = self
            .tree
            .locate_in_envelope_intersecting(&envelope)
            .map(|e| e.data)
            .filter(|&i| {
                self.lanes[i]
                    .centerline
                    .windows(2)
                    .any(|w| segment_meets_box(w[0], w[1], min, max))
            })
            .collect();
        out.sort_unstable();
        out
    }

    /// Distance (metres) from `p` to the centerline of lane `index`.
    pub fn distance_to_lane(&self, index: usize, p: Point2) -> f64 {
        distance_to_polyline(p, &self.lanes[index].centerline)
    }
}
