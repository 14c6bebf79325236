//! CommonRoad scenario XML (formats 2018b and 2020a): lanelets become lanes and
//! dynamic obstacles become tracks; a scene is cut into Argoverse-1-shaped windows.
//!
//! Dynamic obstacles are `<obstacle>` elements with `<role>dynamic</role>` in
//! 2018b and `<dynamicObstacle>` elements in 2020a. Lanelet centerline = mean of
//! the two bounds after resampling both by arc length; `adjacentLeft/Right` with
//! `drivingDir="same"` become neighbours (opposite-direction ones are not lanes one
//! can change into). `<laneletType>` (2020a on, a set) decides what a lanelet
//! is: one typed `sidewalk`, `crosswalk` or `border` without a type saying a
//! vehicle uses it becomes a map feature (links to it are dropped), `busLane` /
//! `busStop` a bus lane, `bicycleLane` a bike lane, anything else a vehicle
//! lane; a type the format does not define is an error. `userBidirectional` is not read:
//! every lanelet is one lane in its bounds' direction.
//!
//! Uncertain states (2018b files from real sensors) give a position set and value
//! intervals: the set's centre and the interval midpoints are used. A state
//! without `<orientation>` or `<velocity>` (both optional in the schema) has no
//! heading or velocity; `<time>` and `<position>` are required.
//!
//! Windows: [`WindowOptions`] (default 2 s observed + 3 s predicted, stride 1 s)
//! at the file's native `timeStepSize` (10 Hz gives the Argoverse 1 shape, 20 + 30
//! steps; a 0.2 s file gives 10 + 15, positions are never interpolated). Every
//! vehicle present at every step of a window is a focal track: one scenario per
//! (window, focal vehicle), id `<benchmarkID>_t<first step>_<obstacle id>`.

use std::path::Path;
use std::sync::Arc;

use frenet::Point2;
use roxmltree::Node;

use crate::error::{ErrorKind, Result, SceneError};
use crate::geom::midline;
use crate::input::read_text;
use crate::map::{LaneMap, LaneType, MapFeature, RawLane};
use crate::{DatasetKind, ObjectType, Scenario, Track, TrackCategory, TrackState};

/// How a scene is cut into scenarios.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WindowOptions {
    /// Observed duration, seconds.
    pub obs_s: f64,
    /// Predicted duration, seconds.
    pub pred_s: f64,
    /// Offset between consecutive windows, seconds.
    pub stride_s: f64,
}

/// Most time steps a dense scene may span (CommonRoad `time`, and the dense
/// [`crate::interaction::read_scene`]): 10 million, 11.6 days at 10 Hz. A
/// corrupt value beyond it would otherwise allocate a state slot per step.
/// (INTERACTION's [`crate::interaction::read_scenarios`] keeps no slot per
/// step and needs no such limit.)
pub const MAX_SCENE_STEPS: usize = 10_000_000;

/// Shortest CommonRoad `timeStepSize` read, seconds (10 kHz).
pub const MIN_STEP_S: f64 = 1e-4;

/// Longest CommonRoad `timeStepSize` read, seconds.
pub const MAX_STEP_S: f64 = 3600.0;

impl Default for WindowOptions {
    fn default() -> Self {
        Self {
            obs_s: 2.0,
            pred_s: 3.0,
            stride_s: 1.0,
        }
    }
}

impl std::str::FromStr for WindowOptions {
    type Err = String;
    /// Parses `OBS+PRED` in seconds (`2+3`, `1+3`); the stride stays 1 s.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let (obs, pred) = s
            .split_once('+')
            .ok_or_else(|| format!("'{s}': expected OBS+PRED in seconds, e.g. 2+3"))?;
        let secs = |t: &str| {
            t.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v > 0.0 && *v <= 600.0)
                .ok_or_else(|| format!("'{s}': '{t}' is not a duration in seconds (0 to 600]"))
        };
        Ok(Self {
            obs_s: secs(obs)?,
            pred_s: secs(pred)?,
            ..Self::default()
        })
    }
}

/// A recorded scene before windowing: a CommonRoad file, or an INTERACTION
/// track file with its location's map.
#[derive(Debug)]
pub struct Scene {
    /// The format it was read from.
    pub dataset: DatasetKind,
    /// `benchmarkID` (or the file stem); INTERACTION: `<location>_<NNN>`. Scenario
    /// ids start with it.
    pub benchmark_id: String,
    /// The scenarios' city: the benchmark id (CommonRoad) or the location.
    pub city: String,
    /// Nominal step, seconds (`timeStepSize`).
    pub step_s: f64,
    /// Time of each step, seconds, increasing (`steps` entries).
    pub timestamps_s: Vec<f64>,
    /// The lanelet network.
    pub map: Arc<LaneMap>,
    /// Dynamic obstacles, states indexed by time step from 0 to `steps - 1`.
    pub tracks: Vec<Track>,
    /// Number of time steps covered by any obstacle.
    pub steps: usize,
}

/// Reads a file and cuts it into scenarios.
///
/// # Errors
/// As [`read_scene`]. A scene shorter than one window gives `Ok` with no scenarios.
pub fn read_scenarios(path: &Path, options: &WindowOptions) -> Result<Vec<Scenario>> {
    Ok(windows(&read_scene(path)?, path, options))
}

fn child<'a, 'i>(n: Node<'a, 'i>, name: &str) -> Option<Node<'a, 'i>> {
    n.children()
        .find(|c| c.is_element() && c.tag_name().name() == name)
}

fn children<'a, 'i>(n: Node<'a, 'i>, name: &'static str) -> impl Iterator<Item = Node<'a, 'i>> {
    n.children()
        .filter(move |c| c.is_element() && c.tag_name().name() == name)
}

/// Reads the lanelet network and the dynamic obstacles of one file.
///
/// # Errors
/// Malformed XML, a missing or non-numeric field, a non-finite coordinate, a
/// duplicate id, or a state with an uncertain (non-point) position.
pub fn read_scene(path: &Path) -> Result<Scene> {
    let text = read_text(path)?;
    let doc = crate::xml::parse(path, &text)?;
    let lines = crate::xml::Lines::new(&text);
    let root = doc.root_element();
    if root.tag_name().name() != "commonRoad" {
        return Err(SceneError::at_line(
            path,
            lines.of(root),
            ErrorKind::Unknown {
                what: "root element",
                name: root.tag_name().name().to_string(),
            },
        ));
    }
    let err = |n: Node, kind: ErrorKind| SceneError::at_line(path, lines.of(n), kind);
    let number = |n: Node, field: &str| -> Result<f64> {
        let el =
            child(n, field).ok_or_else(|| err(n, ErrorKind::MissingColumn(field.to_string())))?;
        let t = el.text().unwrap_or("").trim();
        let v: f64 = t.parse().map_err(|_| {
            err(
                el,
                ErrorKind::BadNumber {
                    column: field.to_string(),
                    value: t.to_string(),
                },
            )
        })?;
        if v.abs() <= frenet::MAX_ABS_COORD_M {
            Ok(v)
        } else {
            Err(err(
                el,
                ErrorKind::NonFinite {
                    column: field.to_string(),
                    value: v,
                },
            ))
        }
    };
    let id_attr = |n: Node, attr: &str| -> Result<i64> {
        let t = n
            .attribute(attr)
            .ok_or_else(|| err(n, ErrorKind::MissingColumn(attr.to_string())))?;
        t.trim().parse().map_err(|_| {
            err(
                n,
                ErrorKind::BadNumber {
                    column: attr.to_string(),
                    value: t.to_string(),
                },
            )
        })
    };
    let step_s: f64 = root
        .attribute("timeStepSize")
        .ok_or_else(|| err(root, ErrorKind::MissingColumn("timeStepSize".into())))?
        .trim()
        .parse()
        .ok()
        .filter(|v: &f64| (MIN_STEP_S..=MAX_STEP_S).contains(v))
        .ok_or_else(|| {
            err(
                root,
                ErrorKind::Invalid(format!(
                    "timeStepSize is not a number of seconds from {MIN_STEP_S} to {MAX_STEP_S}"
                )),
            )
        })?;
    let benchmark_id = root.attribute("benchmarkID").map_or_else(
        || {
            path.file_stem()
                .map_or_else(String::new, |s| s.to_string_lossy().into_owned())
        },
        str::to_string,
    );

    let mut lanes = Vec::new();
    let mut features = Vec::new();
    let mut seen = std::collections::HashSet::new();
    let mut tracks: Vec<Track> = Vec::new();
    let mut obstacle_ids = std::collections::HashSet::new();
    let mut max_step = 0usize;
    for el in root.children().filter(Node::is_element) {
        match el.tag_name().name() {
            "lanelet" => {
                let id = id_attr(el, "id")?;
                if !seen.insert(id) {
                    return Err(err(
                        el,
                        ErrorKind::DuplicateId {
                            what: "lanelet",
                            id: id.to_string(),
                        },
                    ));
                }
                let bound = |name: &str| -> Result<Vec<Point2>> {
                    let b = child(el, name)
                        .ok_or_else(|| err(el, ErrorKind::MissingColumn(name.to_string())))?;
                    let pts = children(b, "point")
                        .map(|p| Ok(Point2::new(number(p, "x")?, number(p, "y")?)))
                        .collect::<Result<Vec<_>>>()?;
                    if pts.len() < 2 {
                        return Err(err(
                            b,
                            ErrorKind::Invalid(format!(
                                "{name} has {} point(s), need 2",
                                pts.len()
                            )),
                        ));
                    }
                    Ok(pts)
                };
                let (left, right) = (bound("leftBound")?, bound("rightBound")?);
                // Both bounds run in driving direction: a reversed one would
                // fold the centerline onto itself.
                let (l0, l1, r0, r1) = (
                    left[0],
                    left[left.len() - 1],
                    right[0],
                    right[right.len() - 1],
                );
                if l0.distance(r1) + l1.distance(r0) < l0.distance(r0) + l1.distance(r1) {
                    return Err(err(
                        el,
                        ErrorKind::Invalid(format!(
                            "lanelet {id}: rightBound runs against leftBound (each must be in driving direction)"
                        )),
                    ));
                }
                let refs = |name: &'static str| {
                    children(el, name)
                        .map(|n| id_attr(n, "ref"))
                        .collect::<Result<Vec<_>>>()
                };
                let neighbour = |name: &str| -> Result<Option<i64>> {
                    match child(el, name) {
                        Some(n) if n.attribute("drivingDir") == Some("same") => {
                            Ok(Some(id_attr(n, "ref")?))
                        }
                        _ => Ok(None),
                    }
                };
                let lane_type = lanelet_lane_type(el).map_err(|name| {
                    err(
                        el,
                        ErrorKind::Unknown {
                            what: "laneletType",
                            name,
                        },
                    )
                })?;
                let Some(lane_type) = lane_type else {
                    // Sidewalks, crosswalks and borders are kept as map
                    // features (their outline), never offered as lanes.
                    let mut outline = left.clone();
                    outline.extend(right.iter().rev());
                    features.push(MapFeature {
                        id,
                        kind: lanelet_types(el).collect::<Vec<_>>().join("+"),
                        points: outline,
                        closed: true,
                    });
                    continue;
                };
                lanes.push(RawLane {
                    lane_type,
                    predecessors: refs("predecessor")?,
                    successors: refs("successor")?,
                    left_neighbor: neighbour("adjacentLeft")?,
                    right_neighbor: neighbour("adjacentRight")?,
                    left_boundary: Some(left.clone()),
                    right_boundary: Some(right.clone()),
                    ..RawLane::new(id, midline(&left, &right))
                });
            }
            "obstacle" | "dynamicObstacle" => {
                let dynamic = el.tag_name().name() == "dynamicObstacle"
                    || child(el, "role").and_then(|r| r.text()).map(str::trim) == Some("dynamic");
                if !dynamic {
                    continue;
                }
                let id = id_attr(el, "id")?;
                let kind = child(el, "type")
                    .and_then(|t| t.text())
                    .unwrap_or("unknown")
                    .trim();
                let object_type = object_type(kind).ok_or_else(|| {
                    err(
                        el,
                        ErrorKind::Unknown {
                            what: "obstacle type",
                            name: kind.to_string(),
                        },
                    )
                })?;
                let initial = child(el, "initialState")
                    .ok_or_else(|| err(el, ErrorKind::MissingColumn("initialState".into())))?;
                let mut states: Vec<(usize, TrackState)> = Vec::new();
                let trajectory = child(el, "trajectory")
                    .into_iter()
                    .flat_map(|t| children(t, "state"));
                for s in std::iter::once(initial).chain(trajectory) {
                    let position = child(s, "position")
                        .ok_or_else(|| err(s, ErrorKind::MissingColumn("position".into())))?;
                    // An exact <point>, or the centre of an uncertain <rectangle> / <circle>.
                    let point = child(position, "point")
                        .or_else(|| {
                            child(position, "rectangle")
                                .or_else(|| child(position, "circle"))
                                .and_then(|shape| child(shape, "center"))
                        })
                        .ok_or_else(|| {
                            err(
                                position,
                                ErrorKind::Invalid(
                                    "position is not a <point>, <rectangle> or <circle>".into(),
                                ),
                            )
                        })?;
                    // An <exact> value, or the midpoint of an interval; `None` when
                    // the state has no such element.
                    let optional = |field: &str| -> Result<Option<f64>> {
                        let Some(f) = child(s, field) else {
                            return Ok(None);
                        };
                        if child(f, "exact").is_some() {
                            return number(f, "exact").map(Some);
                        }
                        let (a, b) = (number(f, "intervalStart")?, number(f, "intervalEnd")?);
                        if field == "orientation" && a - b > std::f64::consts::PI {
                            // An angle interval through ±π (start 3.10, end −3.10):
                            // its middle, counter-clockwise from the start.
                            let mid = a + 0.5 * (b - a).rem_euclid(std::f64::consts::TAU);
                            return Ok(Some(frenet::wrap_angle(mid)));
                        }
                        if b < a {
                            return Err(err(
                                f,
                                ErrorKind::Invalid(format!(
                                    "{field} interval runs backwards ({a} to {b})"
                                )),
                            ));
                        }
                        Ok(Some(0.5 * (a + b)))
                    };
                    let time = optional("time")?
                        .ok_or_else(|| err(s, ErrorKind::MissingColumn("time".into())))?;
                    if !(time >= 0.0 && time.fract() == 0.0 && time < MAX_SCENE_STEPS as f64) {
                        return Err(err(
                            s,
                            ErrorKind::Invalid(format!(
                                "time {time} is not a step index (0 to {})",
                                MAX_SCENE_STEPS - 1
                            )),
                        ));
                    }
                    if states.iter().any(|(t, _)| *t == time as usize) {
                        return Err(err(
                            s,
                            ErrorKind::Invalid(format!(
                                "time step {time} of obstacle {id} appears twice"
                            )),
                        ));
                    }
                    // The schema makes orientation and velocity optional: a state
                    // without them has no heading or no velocity (the speed is
                    // along the heading, so it needs both).
                    let heading = optional("orientation")?;
                    let speed = optional("velocity")?;
                    states.push((
                        time as usize,
                        TrackState {
                            position: Point2::new(number(point, "x")?, number(point, "y")?),
                            heading_rad: heading,
                            velocity_mps: heading
                                .zip(speed)
                                .map(|(h, v)| (v * h.cos(), v * h.sin())),
                        },
                    ));
                }
                let last = states.iter().map(|s| s.0).max().unwrap_or(0);
                max_step = max_step.max(last);
                let mut by_step = vec![None; last + 1];
                for (t, state) in states {
                    by_step[t] = Some(state);
                }
                if !obstacle_ids.insert(id) {
                    return Err(err(
                        el,
                        ErrorKind::DuplicateId {
                            what: "obstacle",
                            id: id.to_string(),
                        },
                    ));
                }
                tracks.push(Track {
                    id: id.to_string(),
                    object_type,
                    category: TrackCategory::Other,
                    states: by_step,
                });
            }
            _ => {}
        }
    }
    let steps = if tracks.is_empty() { 0 } else { max_step + 1 };
    for t in &mut tracks {
        t.states.resize(steps, None);
    }
    // Links from lanes to the lanelets kept as features (a road's
    // `adjacentRight` sidewalk) are not broken data: drop them.
    let feature_ids: std::collections::HashSet<i64> = features.iter().map(|f| f.id).collect();
    for lane in &mut lanes {
        lane.predecessors.retain(|id| !feature_ids.contains(id));
        lane.successors.retain(|id| !feature_ids.contains(id));
        for side in [&mut lane.left_neighbor, &mut lane.right_neighbor] {
            if side.is_some_and(|id| feature_ids.contains(&id)) {
                *side = None;
            }
        }
    }
    let map = LaneMap::new(benchmark_id.clone(), lanes)
        .map_err(|e| SceneError::in_file(path, ErrorKind::Invalid(e.to_string())))?
        .with_features(features);
    Ok(Scene {
        dataset: DatasetKind::CommonRoad,
        city: benchmark_id.clone(),
        benchmark_id,
        step_s,
        timestamps_s: (0..steps).map(|k| k as f64 * step_s).collect(),
        map: Arc::new(map),
        tracks,
        steps,
    })
}

/// The `<laneletType>` values of a lanelet (2020a on; none in 2018b).
fn lanelet_types<'a>(el: Node<'a, '_>) -> impl Iterator<Item = &'a str> {
    children(el, "laneletType").filter_map(|t| t.text().map(str::trim))
}

/// What a lanelet is, from its `<laneletType>`s (commonroad-io's `LaneletType`
/// values, a set): `None` (a map feature) when it has a type no vehicle drives
/// on (`sidewalk`, `crosswalk`, `border`) and no type that says a vehicle uses
/// it (`busLane`, `bicycleLane`, `mainCarriageWay`, `driveWay`, ...; the
/// surroundings types `urban`, `country`, `highway`, `interstate`,
/// `intersection`, `restricted` and `unknown` do not count); else a bus lane
/// for `busLane` / `busStop`, a bike lane for `bicycleLane`, and a vehicle lane
/// otherwise (also with no type, 2018b).
///
/// # Errors
/// A type the format does not define: its name.
fn lanelet_lane_type(el: Node) -> std::result::Result<Option<LaneType>, String> {
    const WALKED: [&str; 3] = ["sidewalk", "crosswalk", "border"];
    const USED: [&str; 9] = [
        "mainCarriageWay",
        "driveWay",
        "accessRamp",
        "exitRamp",
        "shoulder",
        "parking",
        "busLane",
        "busStop",
        "bicycleLane",
    ];
    const SURROUNDINGS: [&str; 7] = [
        "urban",
        "country",
        "highway",
        "interstate",
        "intersection",
        "restricted",
        "unknown",
    ];
    let types: Vec<&str> = lanelet_types(el).collect();
    if let Some(bad) = types
        .iter()
        .find(|t| !WALKED.contains(t) && !USED.contains(t) && !SURROUNDINGS.contains(t))
    {
        return Err((*bad).to_string());
    }
    if types.iter().any(|t| WALKED.contains(t)) && !types.iter().any(|t| USED.contains(t)) {
        return Ok(None);
    }
    let has = |name: &str| types.contains(&name);
    Ok(Some(if has("busLane") || has("busStop") {
        LaneType::Bus
    } else if has("bicycleLane") {
        LaneType::Bike
    } else {
        LaneType::Vehicle
    }))
}

/// The object type of a CommonRoad obstacle `<type>` (commonroad-io's
/// `ObstacleType` values); `None` for a name the format does not define.
fn object_type(kind: &str) -> Option<ObjectType> {
    Some(match kind {
        "car" | "priorityVehicle" | "taxi" => ObjectType::Vehicle,
        "truck" => ObjectType::Truck,
        "bus" => ObjectType::Bus,
        "motorcycle" => ObjectType::Motorcyclist,
        "bicycle" => ObjectType::Cyclist,
        "pedestrian" => ObjectType::Pedestrian,
        "parkedVehicle" | "constructionZone" | "roadBoundary" | "building" | "pillar"
        | "median_strip" => ObjectType::Static,
        "unknown" | "train" => ObjectType::Unknown,
        _ => return None,
    })
}

/// Number of steps of a window part lasting `seconds` at `step_s`.
pub(crate) fn steps_for(seconds: f64, step_s: f64) -> usize {
    (seconds / step_s).round().max(1.0) as usize
}

/// Cuts a scene into scenarios (see the module docs).
pub fn windows(scene: &Scene, path: &Path, options: &WindowOptions) -> Vec<Scenario> {
    windows_in_steps(
        scene,
        path,
        steps_for(options.obs_s, scene.step_s),
        steps_for(options.pred_s, scene.step_s),
        steps_for(options.stride_s, scene.step_s),
    )
}

/// [`windows`] with the window given in steps: `obs` observed and `pred`
/// predicted steps (each at least 1), a new window every `stride` steps.
pub(crate) fn windows_in_steps(
    scene: &Scene,
    path: &Path,
    obs: usize,
    pred: usize,
    stride: usize,
) -> Vec<Scenario> {
    let stride = stride.max(1);
    let len = obs.saturating_add(pred);
    let mut out = Vec::new();
    let mut start: usize = 0;
    while start.checked_add(len).is_some_and(|end| end <= scene.steps) {
        let range = start..start + len;
        let present: Vec<&Track> = scene
            .tracks
            .iter()
            .filter(|t| t.states[range.clone()].iter().any(Option::is_some))
            .collect();
        for (f, focal) in present.iter().enumerate() {
            if !focal.object_type.is_vehicle()
                || focal.states[range.clone()].iter().any(Option::is_none)
            {
                continue;
            }
            let tracks = present
                .iter()
                .enumerate()
                .map(|(k, t)| Track {
                    id: t.id.clone(),
                    object_type: t.object_type,
                    category: if k == f {
                        TrackCategory::Focal
                    } else {
                        TrackCategory::Other
                    },
                    states: t.states[range.clone()].to_vec(),
                })
                .collect();
            out.push(Scenario {
                id: format!("{}_t{}_{}", scene.benchmark_id, start, focal.id),
                dataset: scene.dataset,
                city: scene.city.clone(),
                source_file: path.to_path_buf(),
                timestamps_s: scene.timestamps_s[range.clone()].to_vec(),
                step_hz: 1.0 / scene.step_s,
                obs_steps: obs,
                pred_steps: pred,
                tracks,
                focal: f,
                map: Some(Arc::clone(&scene.map)),
            });
        }
        start = start.saturating_add(stride);
    }
    out
}
