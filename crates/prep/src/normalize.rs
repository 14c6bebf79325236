//! Normalizers: a scenario in, a tensor-ready [`Sample`] out, and the way back.
//!
//! * [`Frame::Cartesian`]: agent-centric, origin at the focal agent's last observed
//!   position, x axis along its heading (HiVT, LaneGCN).
//! * [`Frame::Frenet`] (Frenét+): every position (focal, neighbours, lane points)
//!   as `(s − s_1, d)` along the selected reference path, `s_1` being the arc
//!   length of the first observed position; headings relative to the path tangent.
//!   Only observed steps choose the path.
//!
//! Coordinates are f64 until the sample is written; the sample holds f32 in its own
//! frame (small numbers) and the f64 metadata needed to go back.

use std::collections::HashMap;

use frenet::{Point2, ReferencePath};
use scene::{Scenario, Track};
use serde::{Deserialize, Serialize};

use crate::PrepError;
use crate::candidates::{CandidateConfig, Candidates, motion_heading, polyline};
use crate::frame::{Frame, Projection, Ranking};
use crate::select::{Ranked, select_reference, tied};

/// Everything that determines a sample (and so the cache key).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NormalizerConfig {
    /// The frame.
    pub frame: Frame,
    /// Candidate search (Frenet frame).
    pub candidates: CandidateConfig,
    /// Reference paths kept in the sample, best first (the single-trajectory
    /// baselines use one mode per path).
    pub top_k: usize,
    /// Neighbours come within this distance of the focal agent at some observed step, metres.
    pub neighbour_radius_m: f64,
    /// Most neighbours kept (nearest at the last observed step first).
    pub max_neighbours: usize,
    /// Lanes whose centerline passes within this of the last observed position, metres.
    pub lane_radius_m: f64,
    /// Most lanes kept (nearest first).
    pub max_lanes: usize,
    /// [`Frame::FrenetRoutes`]: lane candidates kept as routes, P (1 to
    /// [`crate::frame::MAX_ROUTE_PATHS`], at most `top_k`); unset:
    /// [`crate::frame::DEFAULT_ROUTE_PATHS`]. Other frames ignore it (and
    /// leave it unset, so their cache keys do not change).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub route_paths: Option<usize>,
}

impl Default for NormalizerConfig {
    fn default() -> Self {
        Self {
            frame: Frame::Frenet,
            candidates: CandidateConfig::default(),
            top_k: 6,
            neighbour_radius_m: 50.0,
            max_neighbours: 64,
            lane_radius_m: 50.0,
            max_lanes: 128,
            route_paths: None,
        }
    }
}

/// Largest accepted `candidates.max_per_seed`: forward branches per seed lane.
pub const MAX_BRANCHES_PER_SEED: usize = 256;
/// Largest accepted `candidates.max_depth`: lanes followed from a seed.
pub const MAX_SEARCH_DEPTH: usize = 200;

impl NormalizerConfig {
    /// [`Self::route_paths`], or [`crate::frame::DEFAULT_ROUTE_PATHS`] when unset.
    pub fn route_paths_or_default(&self) -> usize {
        self.route_paths
            .unwrap_or(crate::frame::DEFAULT_ROUTE_PATHS)
    }

    /// Rejects values normalization cannot use; nothing is clamped.
    ///
    /// # Errors
    /// The first bad field, with the reason.
    pub fn check(&self) -> Result<(), PrepError> {
        let bad = |field, why: String| Err(PrepError::Config { field, why });
        if self.top_k == 0 {
            return bad(
                "top_k",
                "must be at least 1 (the selected path), got 0".into(),
            );
        }
        if let Some(p) = self.route_paths {
            let max = crate::frame::MAX_ROUTE_PATHS.min(self.top_k);
            if !(1..=max).contains(&p) {
                return bad(
                    "route_paths",
                    format!(
                        "must be in 1..={max} (at most {} and at most top_k = {}), got {p}",
                        crate::frame::MAX_ROUTE_PATHS,
                        self.top_k
                    ),
                );
            }
        }
        let c = &self.candidates;
        // Hard bounds of the candidate search: the work per scenario stays bounded
        // whatever the lane graph (a depth-first search over successors).
        if !(1..=MAX_BRANCHES_PER_SEED).contains(&c.max_per_seed) {
            return bad(
                "candidates.max_per_seed",
                format!(
                    "must be in 1..={MAX_BRANCHES_PER_SEED}, got {}",
                    c.max_per_seed
                ),
            );
        }
        if !(1..=MAX_SEARCH_DEPTH).contains(&c.max_depth) {
            return bad(
                "candidates.max_depth",
                format!("must be in 1..={MAX_SEARCH_DEPTH}, got {}", c.max_depth),
            );
        }
        for (field, v) in [
            ("candidates.seed_radius_m", c.seed_radius_m),
            ("candidates.max_seed_radius_m", c.max_seed_radius_m),
            ("candidates.min_forward_m", c.min_forward_m),
            ("candidates.horizon_factor", c.horizon_factor),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= 10_000.0) {
                return bad(field, format!("must be in (0, 10000], got {v}"));
            }
        }
        for (field, v) in [
            ("neighbour_radius_m", self.neighbour_radius_m),
            ("lane_radius_m", self.lane_radius_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(field, format!("must be a finite distance ≥ 0 m, got {v}"));
            }
        }
        Ok(())
    }
}

/// Attributes of one lane in a sample, with its topology among the sample's lanes.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LaneAttributes {
    /// Dataset lane id.
    pub lane_id: i64,
    /// Inside an intersection.
    pub is_intersection: bool,
    /// −1 left, 0 none, 1 right.
    pub turn: i8,
    /// Governed by a traffic control.
    pub has_traffic_control: bool,
    /// Lanes of the sample leading into this one (indices into the sample's
    /// `lane_attributes`; lanes of the map outside the sample are left out).
    pub predecessors: Vec<u32>,
    /// Lanes of the sample this one leads into.
    pub successors: Vec<u32>,
    /// The same-direction neighbour to the left, if it is in the sample.
    pub left: Option<u32>,
    /// The same-direction neighbour to the right, if it is in the sample.
    pub right: Option<u32>,
}

/// How to go from sample coordinates back to the city frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum SampleTransform {
    /// `city = origin + R(heading) · sample`.
    Cartesian {
        /// The focal agent's last observed position, city frame.
        origin: [f64; 2],
        /// The frame's x axis, radians in the city frame.
        heading_rad: f64,
    },
    /// `city = path.to_city(s + s_offset, d)` along `paths[0]`.
    Frenet {
        /// Reference polylines (city frame), best first; the sample is along `paths[0]`.
        paths: Vec<Vec<[f64; 2]>>,
        /// Lane ids of each path.
        path_lanes: Vec<Vec<i64>>,
        /// S1 + S2 score of each path.
        scores: Vec<f64>,
        /// `s_1`, per path: arc length of the first observed position on it, metres.
        s_offsets: Vec<f64>,
        /// True when no lane was usable and the path is a straight line along the
        /// agent's heading (then the sample equals a rotated Cartesian one).
        fallback: bool,
        /// Interpolated-normal Frenét (Frenét+) or plain orthogonal projection (argo-nt).
        #[serde(default)]
        projection: Projection,
    },
}

/// One scenario, normalized: f32 arrays in the sample frame, ready for tensors.
///
/// Shapes: `focal_history` [obs]; `focal_future` [pred]; `neighbour_history`
/// [N][obs] with `neighbour_history_mask` [N][obs] (masked entries are 0);
/// `neighbour_future` [N][pred] with its mask; `lane_vectors` [V] as
/// `(x0, y0, x1, y1)` with `lane_of_vector` [V] indexing `lane_attributes` [L].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Scenario id.
    pub scenario_id: String,
    /// City or map name.
    pub city: String,
    /// Frame of every coordinate below.
    pub frame: Frame,
    /// Observed steps.
    pub obs_steps: usize,
    /// Steps to predict.
    pub pred_steps: usize,
    /// Focal positions at the observed steps, metres.
    pub focal_history: Vec<[f32; 2]>,
    /// Focal heading at the observed steps relative to the frame, radians, where known.
    pub focal_heading: Option<Vec<f32>>,
    /// Focal ground-truth future, when the scenario has one.
    pub focal_future: Option<Vec<[f32; 2]>>,
    /// Neighbour track ids.
    pub neighbour_ids: Vec<String>,
    /// Neighbour positions at the observed steps.
    pub neighbour_history: Vec<Vec<[f32; 2]>>,
    /// Which neighbour history entries are observed.
    pub neighbour_history_mask: Vec<Vec<bool>>,
    /// Neighbour future positions (empty vectors when the scenario has no future).
    pub neighbour_future: Vec<Vec<[f32; 2]>>,
    /// Which neighbour future entries are observed.
    pub neighbour_future_mask: Vec<Vec<bool>>,
    /// Lane centerline segments `(x0, y0, x1, y1)`.
    pub lane_vectors: Vec<[f32; 4]>,
    /// Lane (index into `lane_attributes`) of each vector.
    pub lane_of_vector: Vec<u32>,
    /// One entry per lane.
    pub lane_attributes: Vec<LaneAttributes>,
    /// The way back to the city frame.
    pub transform: SampleTransform,
}

/// A ready transform between the city frame and one sample frame.
#[derive(Clone, Debug)]
pub enum FrameMap {
    /// Agent-centric.
    Cartesian {
        /// Origin, city frame.
        origin: Point2,
        /// cos and sin of the heading.
        cos_sin: (f64, f64),
    },
    /// Along a reference path, `s` measured from `s_offset`.
    Frenet {
        /// The path.
        path: ReferencePath,
        /// Arc length subtracted from `s`.
        s_offset: f64,
        /// How points are projected.
        projection: Projection,
    },
}

impl FrameMap {
    /// City → sample frame.
    ///
    /// # Errors
    /// A point the projection cannot take (non-finite, or beyond the coordinate limit).
    pub fn to_sample(&self, p: Point2) -> Result<[f64; 2], PrepError> {
        Ok(match self {
            FrameMap::Cartesian {
                origin,
                cos_sin: (c, s),
            } => {
                let (dx, dy) = (p.x - origin.x, p.y - origin.y);
                [c * dx + s * dy, -s * dx + c * dy]
            }
            FrameMap::Frenet {
                path,
                s_offset,
                projection: Projection::Orthogonal,
            } => {
                let (s, d) = path.orthogonal_projection(p)?;
                [s - s_offset, d]
            }
            FrameMap::Frenet { path, s_offset, .. } => {
                let f = path.to_frenet(p)?;
                [f.s - s_offset, f.d]
            }
        })
    }

    /// Transforms a run of consecutive points (uses the sweep in the Frenet frame).
    ///
    /// # Errors
    /// As [`FrameMap::to_sample`], for the first point that fails.
    pub fn to_sample_many(&self, points: &[Point2]) -> Result<Vec<[f64; 2]>, PrepError> {
        match self {
            FrameMap::Cartesian { .. }
            | FrameMap::Frenet {
                projection: Projection::Orthogonal,
                ..
            } => points.iter().map(|&p| self.to_sample(p)).collect(),
            FrameMap::Frenet { path, s_offset, .. } => {
                let mut sweep = path.sweep();
                points
                    .iter()
                    .map(|&p| {
                        let f = sweep.to_frenet(p)?;
                        Ok([f.s - s_offset, f.d])
                    })
                    .collect()
            }
        }
    }

    /// Sample frame → city.
    ///
    /// # Errors
    /// A non-finite or out-of-range sample coordinate.
    pub fn to_city(&self, q: [f64; 2]) -> Result<Point2, PrepError> {
        Ok(match self {
            FrameMap::Cartesian {
                origin,
                cos_sin: (c, s),
            } => Point2::new(
                origin.x + c * q[0] - s * q[1],
                origin.y + s * q[0] + c * q[1],
            ),
            FrameMap::Frenet {
                path,
                s_offset,
                projection: Projection::Orthogonal,
            } => path.orthogonal_to_city(q[0] + s_offset, q[1])?,
            FrameMap::Frenet { path, s_offset, .. } => path.to_city(q[0] + s_offset, q[1])?,
        })
    }

    /// A heading relative to the frame at sample position `q` → city frame (the
    /// inverse of [`FrameMap::heading_to_sample`]).
    pub fn heading_to_city(&self, q: [f64; 2], heading_rad: f64) -> f64 {
        match self {
            FrameMap::Cartesian {
                cos_sin: (c, s), ..
            } => frenet::wrap_angle(heading_rad + s.atan2(*c)),
            FrameMap::Frenet { path, s_offset, .. } => {
                path.heading_to_city(q[0] + s_offset, heading_rad)
            }
        }
    }

    /// A city-frame heading relative to the frame at sample position `q`.
    pub fn heading_to_sample(&self, q: [f64; 2], heading_rad: f64) -> f64 {
        match self {
            FrameMap::Cartesian {
                cos_sin: (c, s), ..
            } => frenet::wrap_angle(heading_rad - s.atan2(*c)),
            FrameMap::Frenet { path, s_offset, .. } => {
                path.heading_to_frenet(q[0] + s_offset, heading_rad)
            }
        }
    }
}

fn to_f32(q: [f64; 2]) -> [f32; 2] {
    [q[0] as f32, q[1] as f32]
}

impl SampleTransform {
    /// The frame map of reference path `k` (0: the sample's own frame).
    ///
    /// # Errors
    /// `k` out of range, or a stored path that no longer builds.
    pub fn frame_map(&self, k: usize) -> Result<FrameMap, PrepError> {
        match self {
            SampleTransform::Cartesian {
                origin,
                heading_rad,
            } => Ok(FrameMap::Cartesian {
                origin: Point2::new(origin[0], origin[1]),
                cos_sin: (heading_rad.cos(), heading_rad.sin()),
            }),
            SampleTransform::Frenet {
                paths,
                s_offsets,
                projection,
                ..
            } => {
                let line = paths.get(k).ok_or(PrepError::NoSuchPath {
                    index: k,
                    count: paths.len(),
                })?;
                let pts: Vec<Point2> = line.iter().map(|p| Point2::new(p[0], p[1])).collect();
                Ok(FrameMap::Frenet {
                    path: ReferencePath::new(&pts)?,
                    s_offset: s_offsets[k],
                    projection: *projection,
                })
            }
        }
    }
}

impl Sample {
    /// Checks a sample read back from storage: array lengths agree with
    /// `obs_steps`, `pred_steps` and each other, and every coordinate is finite.
    ///
    /// # Errors
    /// The first inconsistency, as a message.
    pub fn check(&self) -> Result<(), String> {
        let finite = |v: &[[f32; 2]]| v.iter().flatten().all(|x| x.is_finite());
        if self.focal_history.len() != self.obs_steps || !finite(&self.focal_history) {
            return Err(format!(
                "focal history of {} steps (obs_steps {}) or not finite",
                self.focal_history.len(),
                self.obs_steps
            ));
        }
        if let Some(f) = &self.focal_future
            && (f.len() != self.pred_steps || !finite(f))
        {
            return Err(format!(
                "focal future of {} steps (pred_steps {}) or not finite",
                f.len(),
                self.pred_steps
            ));
        }
        let n = self.neighbour_ids.len();
        if [
            self.neighbour_history.len(),
            self.neighbour_history_mask.len(),
            self.neighbour_future.len(),
            self.neighbour_future_mask.len(),
        ]
        .iter()
        .any(|&l| l != n)
            || self
                .neighbour_history
                .iter()
                .any(|h| h.len() != self.obs_steps || !finite(h))
        {
            return Err("neighbour arrays of inconsistent length or not finite".into());
        }
        if self.lane_of_vector.len() != self.lane_vectors.len()
            || self
                .lane_of_vector
                .iter()
                .any(|&l| l as usize >= self.lane_attributes.len())
            || self.lane_vectors.iter().flatten().any(|x| !x.is_finite())
            || self.lane_attributes.iter().any(|a| {
                a.predecessors
                    .iter()
                    .chain(&a.successors)
                    .chain(a.left.iter())
                    .chain(a.right.iter())
                    .any(|&l| l as usize >= self.lane_attributes.len())
            })
        {
            return Err(
                "lane vectors or lane topology inconsistent with the lanes, or not finite".into(),
            );
        }
        Ok(())
    }

    /// A Cartesian sample (the identity transform) with a focal history and
    /// future and nothing else: for tests, probes and warm-up passes.
    pub fn focal_only(id: String, history: Vec<[f32; 2]>, future: Vec<[f32; 2]>) -> Self {
        Sample {
            scenario_id: id,
            city: String::new(),
            frame: Frame::Cartesian,
            obs_steps: history.len(),
            pred_steps: future.len(),
            focal_history: history,
            focal_heading: None,
            focal_future: Some(future),
            neighbour_ids: Vec::new(),
            neighbour_history: Vec::new(),
            neighbour_history_mask: Vec::new(),
            neighbour_future: Vec::new(),
            neighbour_future_mask: Vec::new(),
            lane_vectors: Vec::new(),
            lane_of_vector: Vec::new(),
            lane_attributes: Vec::new(),
            transform: SampleTransform::Cartesian {
                origin: [0.0, 0.0],
                heading_rad: 0.0,
            },
        }
    }

    /// Reference paths the sample holds (1 for a Cartesian sample).
    pub fn path_count(&self) -> usize {
        match &self.transform {
            SampleTransform::Cartesian { .. } => 1,
            SampleTransform::Frenet { paths, .. } => paths.len(),
        }
    }

    /// The same scene with every position and heading in the frame of reference
    /// path `k`, and the transform's paths reordered so that `k` comes first
    /// (the others keep their order): a model run on it predicts in the frame of
    /// path `k` of `self`. Masked (unobserved) entries stay 0. Positions go
    /// through the city frame in f64 (round trip ~1e-6 m).
    ///
    /// # Errors
    /// `k` out of range ([`Sample::path_count`]), or a point the frames cannot take.
    pub fn reframed(&self, k: usize) -> Result<Sample, PrepError> {
        let count = self.path_count();
        if k >= count {
            return Err(PrepError::NoSuchPath { index: k, count });
        }
        if k == 0 {
            return Ok(self.clone());
        }
        let (from, to) = (self.transform.frame_map(0)?, self.transform.frame_map(k)?);
        let move_point = |q: [f32; 2]| -> Result<[f32; 2], PrepError> {
            let city = from.to_city([f64::from(q[0]), f64::from(q[1])])?;
            Ok(to_f32(to.to_sample(city)?))
        };
        let move_run =
            |run: &[[f32; 2]], mask: Option<&[bool]>| -> Result<Vec<[f32; 2]>, PrepError> {
                run.iter()
                    .enumerate()
                    .map(|(t, &q)| {
                        if mask.is_some_and(|m| !m.get(t).copied().unwrap_or(false)) {
                            Ok(q)
                        } else {
                            move_point(q)
                        }
                    })
                    .collect()
            };
        let mut out = self.clone();
        out.focal_history = move_run(&self.focal_history, None)?;
        if let (Some(h), true) = (
            &self.focal_heading,
            self.focal_history.len() == out.focal_history.len(),
        ) {
            out.focal_heading = Some(
                h.iter()
                    .zip(self.focal_history.iter().zip(&out.focal_history))
                    .map(|(&a, (q0, qk))| {
                        let city = from
                            .heading_to_city([f64::from(q0[0]), f64::from(q0[1])], f64::from(a));
                        to.heading_to_sample([f64::from(qk[0]), f64::from(qk[1])], city) as f32
                    })
                    .collect(),
            );
        }
        if let Some(f) = &self.focal_future {
            out.focal_future = Some(move_run(f, None)?);
        }
        for (i, h) in self.neighbour_history.iter().enumerate() {
            out.neighbour_history[i] =
                move_run(h, self.neighbour_history_mask.get(i).map(Vec::as_slice))?;
        }
        for (i, f) in self.neighbour_future.iter().enumerate() {
            out.neighbour_future[i] =
                move_run(f, self.neighbour_future_mask.get(i).map(Vec::as_slice))?;
        }
        for v in &mut out.lane_vectors {
            let a = move_point([v[0], v[1]])?;
            let b = move_point([v[2], v[3]])?;
            *v = [a[0], a[1], b[0], b[1]];
        }
        if let SampleTransform::Frenet {
            paths,
            path_lanes,
            scores,
            s_offsets,
            ..
        } = &mut out.transform
        {
            let order: Vec<usize> = std::iter::once(k)
                .chain((0..count).filter(|&j| j != k))
                .collect();
            *paths = order.iter().map(|&j| paths[j].clone()).collect();
            *path_lanes = order.iter().map(|&j| path_lanes[j].clone()).collect();
            *scores = order.iter().map(|&j| scores[j]).collect();
            *s_offsets = order.iter().map(|&j| s_offsets[j]).collect();
        }
        Ok(out)
    }

    /// Predictions in the sample frame (one trajectory per mode) → city frame.
    ///
    /// # Errors
    /// As [`SampleTransform::frame_map`].
    pub fn denormalize(&self, modes: &[Vec<[f32; 2]>]) -> Result<Vec<Vec<Point2>>, PrepError> {
        let map = self.transform.frame_map(0)?;
        modes
            .iter()
            .map(|m| {
                m.iter()
                    .map(|q| map.to_city([f64::from(q[0]), f64::from(q[1])]))
                    .collect()
            })
            .collect()
    }
}

/// Focal heading at the last observed step: from the motion, else the dataset's
/// heading, else 0.
fn focal_heading(track: &Track, obs: usize, observed: &[Point2]) -> f64 {
    motion_heading(observed, 0.5)
        .or_else(|| {
            track
                .states
                .get(obs - 1)
                .copied()
                .flatten()
                .and_then(|s| s.heading_rad)
        })
        .unwrap_or(0.0)
}

/// Normalizes a scenario. The reference path (Frenet frame) is chosen from the
/// observed steps only.
///
/// # Errors
/// A config that fails [`NormalizerConfig::check`], the focal track is missing an
/// observed position, or a path cannot be built.
pub fn normalize(scenario: &Scenario, config: &NormalizerConfig) -> Result<Sample, PrepError> {
    config.check()?;
    let obs = scenario.obs_steps;
    let focal = scenario.focal_track();
    let observed: Vec<Point2> = (0..obs)
        .map(|t| focal.position(t))
        .collect::<Option<_>>()
        .ok_or_else(|| PrepError::FocalIncomplete(scenario.id.clone()))?;
    let last = observed[obs - 1];
    let heading = focal_heading(focal, obs, &observed);

    let (map, transform) = match config.frame.reference() {
        None => (
            FrameMap::Cartesian {
                origin: last,
                cos_sin: (heading.cos(), heading.sin()),
            },
            SampleTransform::Cartesian {
                origin: [last.x, last.y],
                heading_rad: heading,
            },
        ),
        Some((ranking, projection)) => {
            frenet_frame(scenario, &observed, heading, config, ranking, projection)?
        }
    };

    let history = map.to_sample_many(&observed)?;
    let focal_heading = if focal.states[..obs]
        .iter()
        .all(|s| s.is_some_and(|s| s.heading_rad.is_some()))
    {
        Some(
            (0..obs)
                .map(|t| {
                    let h = focal.states[t].and_then(|s| s.heading_rad).unwrap_or(0.0);
                    map.heading_to_sample(history[t], h) as f32
                })
                .collect(),
        )
    } else {
        None
    };
    let steps = scenario.steps();
    let future = if scenario.has_future() {
        let pts: Option<Vec<Point2>> = (obs..obs + scenario.pred_steps)
            .map(|t| focal.position(t))
            .collect();
        match pts {
            Some(p) => Some(map.to_sample_many(&p)?.into_iter().map(to_f32).collect()),
            None => None,
        }
    } else {
        None
    };

    // Neighbours: nearest to the focal agent at some observed step.
    let mut neighbours: Vec<(f64, f64, usize)> = scenario
        .tracks
        .iter()
        .enumerate()
        .filter(|&(i, _)| i != scenario.focal)
        .filter_map(|(i, t)| {
            let closest = (0..obs)
                .filter_map(|k| Some(t.position(k)?.distance(observed[k])))
                .fold(f64::INFINITY, f64::min);
            let at_last = t
                .position(obs - 1)
                .map_or(f64::INFINITY, |p| p.distance(last));
            (closest <= config.neighbour_radius_m).then_some((at_last, closest, i))
        })
        .collect();
    neighbours.sort_by(|a, b| {
        a.0.total_cmp(&b.0)
            .then(a.1.total_cmp(&b.1))
            .then(a.2.cmp(&b.2))
    });
    neighbours.truncate(config.max_neighbours);
    type Part = (Vec<[f32; 2]>, Vec<bool>);
    let track_part = |t: &Track, range: std::ops::Range<usize>| -> Result<Part, PrepError> {
        let mask: Vec<bool> = range.clone().map(|k| t.position(k).is_some()).collect();
        let pts: Vec<Point2> = range.clone().filter_map(|k| t.position(k)).collect();
        let mut mapped = map.to_sample_many(&pts)?.into_iter();
        let values = mask
            .iter()
            .map(|&m| {
                if m {
                    mapped.next().map_or([0.0, 0.0], to_f32)
                } else {
                    [0.0, 0.0]
                }
            })
            .collect();
        Ok((values, mask))
    };
    let mut sample_neighbours = (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for &(_, _, i) in &neighbours {
        let t = &scenario.tracks[i];
        let (h, hm) = track_part(t, 0..obs)?;
        let (f, fm) = if steps > obs {
            track_part(t, obs..steps.min(obs + scenario.pred_steps))?
        } else {
            (Vec::new(), Vec::new())
        };
        sample_neighbours.0.push(t.id.clone());
        sample_neighbours.1.push(h);
        sample_neighbours.2.push(hm);
        sample_neighbours.3.push(f);
        sample_neighbours.4.push(fm);
    }

    // Lanes near the agent, as centerline vectors.
    let (mut lane_vectors, mut lane_of_vector, mut lane_attributes) =
        (Vec::new(), Vec::new(), Vec::new());
    if let Some(lane_map) = &scenario.map {
        let mut near = lane_map.lanes_within(last, config.lane_radius_m);
        near.truncate(config.max_lanes);
        // Map lane index → index in the sample, for the topology.
        let local: HashMap<usize, u32> = near
            .iter()
            .enumerate()
            .map(|(li, &(lane_index, _))| (lane_index, li as u32))
            .collect();
        let in_sample = |lanes: &[usize]| -> Vec<u32> {
            lanes.iter().filter_map(|l| local.get(l).copied()).collect()
        };
        for (li, &(lane_index, _)) in near.iter().enumerate() {
            let lane = lane_map.lane(lane_index);
            let pts = map.to_sample_many(&lane.centerline)?;
            for w in pts.windows(2) {
                lane_vectors.push([
                    w[0][0] as f32,
                    w[0][1] as f32,
                    w[1][0] as f32,
                    w[1][1] as f32,
                ]);
                lane_of_vector.push(li as u32);
            }
            lane_attributes.push(LaneAttributes {
                lane_id: lane.id,
                is_intersection: lane.is_intersection,
                turn: match lane.turn_direction {
                    scene::TurnDirection::Left => -1,
                    scene::TurnDirection::None => 0,
                    scene::TurnDirection::Right => 1,
                },
                has_traffic_control: lane.has_traffic_control,
                predecessors: in_sample(&lane.predecessors),
                successors: in_sample(&lane.successors),
                left: lane.left_neighbor.and_then(|l| local.get(&l).copied()),
                right: lane.right_neighbor.and_then(|l| local.get(&l).copied()),
            });
        }
    }

    Ok(Sample {
        scenario_id: scenario.id.clone(),
        city: scenario.city.clone(),
        frame: config.frame,
        obs_steps: obs,
        pred_steps: scenario.pred_steps,
        focal_history: history.into_iter().map(to_f32).collect(),
        focal_heading,
        focal_future: future,
        neighbour_ids: sample_neighbours.0,
        neighbour_history: sample_neighbours.1,
        neighbour_history_mask: sample_neighbours.2,
        neighbour_future: sample_neighbours.3,
        neighbour_future_mask: sample_neighbours.4,
        lane_vectors,
        lane_of_vector,
        lane_attributes,
        transform,
    })
}

/// Half-length of the straight fallback path, metres.
const FALLBACK_HALF_LENGTH_M: f64 = 300.0;

/// The reference path of [`Frame::FrenetShared`] when the best candidates tie
/// on S1 + S2 ([`tied`], within [`crate::select::TIE_RELATIVE`] of the best
/// score): the lanes every tied candidate starts with, as a path, if they are
/// fewer than the best candidate's and make a valid path; `None` otherwise (no
/// tie, nothing shared, or nothing to drop), and the best candidate is used.
fn shared_path(
    scenario: &Scenario,
    candidates: &Candidates,
    ranked: &[Ranked],
) -> Option<(Vec<usize>, ReferencePath)> {
    let map = scenario.map.as_ref()?;
    let lanes_of_tied: Vec<&[usize]> = tied(ranked)
        .iter()
        .map(|r| candidates.paths[r.index].lanes.as_slice())
        .collect();
    if lanes_of_tied.len() < 2 {
        return None;
    }
    let lead = lanes_of_tied[0];
    let n = (0..lead.len())
        .take_while(|&i| lanes_of_tied.iter().all(|c| c.get(i) == lead.get(i)))
        .count();
    if n == 0 || n == lead.len() {
        return None;
    }
    let lanes = lead[..n].to_vec();
    let path = ReferencePath::new(&polyline(map, &lanes)).ok()?;
    Some((lanes, path))
}

/// Chooses the reference path(s) from the observed positions and builds the frame.
fn frenet_frame(
    scenario: &Scenario,
    observed: &[Point2],
    heading: f64,
    config: &NormalizerConfig,
    ranking: Ranking,
    projection: Projection,
) -> Result<(FrameMap, SampleTransform), PrepError> {
    let selection = select_reference(scenario, observed, ranking, &config.candidates);
    let (candidates, ranked) = (&selection.candidates, &selection.ranked);
    let first = observed[0];
    let mut paths = Vec::new();
    let mut path_lanes = Vec::new();
    let mut scores = Vec::new();
    let mut s_offsets = Vec::new();
    let mut chosen: Option<ReferencePath> = None;
    let routes = config.frame == Frame::FrenetRoutes;
    let mut take = if routes {
        config.route_paths_or_default().min(config.top_k)
    } else {
        config.top_k
    };
    if ranking == Ranking::S1S2Shared
        && let Some((lanes, path)) = shared_path(scenario, candidates, ranked)
    {
        paths.push(path.vertices().iter().map(|p| [p.x, p.y]).collect());
        path_lanes.push(
            lanes
                .iter()
                .map(|&i| scenario.map.as_ref().map_or(0, |m| m.lane(i).id))
                .collect(),
        );
        scores.push(ranked[0].score);
        s_offsets.push(path.to_frenet(first)?.s);
        chosen = Some(path);
        take = take.saturating_sub(1);
    }
    for r in ranked.iter().take(take) {
        let c = &candidates.paths[r.index];
        let s1 = match projection {
            Projection::Interpolated => c.path.to_frenet(first)?.s,
            Projection::Orthogonal => c.path.orthogonal_projection(first)?.0,
        };
        paths.push(c.path.vertices().iter().map(|p| [p.x, p.y]).collect());
        path_lanes.push(
            c.lanes
                .iter()
                .map(|&i| scenario.map.as_ref().map_or(0, |m| m.lane(i).id))
                .collect(),
        );
        scores.push(r.score);
        s_offsets.push(s1);
        if chosen.is_none() {
            chosen = Some(c.path.clone());
        }
    }
    let fallback = chosen.is_none();
    // The straight path along the focal heading: the whole frame when no lane
    // is usable, and the routes frame's last (Cartesian) candidate otherwise.
    let mut push_straight = || -> Result<ReferencePath, PrepError> {
        let last = observed[observed.len() - 1];
        let (c, s) = (heading.cos(), heading.sin());
        let h = FALLBACK_HALF_LENGTH_M;
        let line = [
            Point2::new(last.x - h * c, last.y - h * s),
            Point2::new(last.x + h * c, last.y + h * s),
        ];
        let p = ReferencePath::new(&line)?;
        paths.push(line.iter().map(|q| [q.x, q.y]).collect());
        path_lanes.push(Vec::new());
        scores.push(0.0);
        s_offsets.push(match projection {
            Projection::Interpolated => p.to_frenet(first)?.s,
            Projection::Orthogonal => p.orthogonal_projection(first)?.0,
        });
        Ok(p)
    };
    let path = match chosen {
        Some(p) => {
            if routes {
                push_straight()?;
            }
            p
        }
        None => push_straight()?,
    };
    let s_offset = s_offsets[0];
    Ok((
        FrameMap::Frenet {
            path,
            s_offset,
            projection,
        },
        SampleTransform::Frenet {
            paths,
            path_lanes,
            scores,
            s_offsets,
            fallback,
            projection,
        },
    ))
}
