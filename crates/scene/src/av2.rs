//! Argoverse 2 motion forecasting: `scenario_<id>.parquet` and, in the same folder,
//! `log_map_archive_<id>.json`.
//!
//! 110 steps at 10 Hz (50 observed + 60 future); test-split files hold the 50
//! observed steps only. The real files' columns differ from the published list:
//! `map_id` and `slice_id` are absent from some; neither is needed here.

use std::collections::HashMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use frenet::Point2;
use parquet::file::reader::{FileReader, SerializedFileReader};
use parquet::record::Field;
use serde::Deserialize;

use crate::error::{ErrorKind, Result, SceneError};
use crate::geom::midline;
use crate::map::{LaneMap, LaneType, RawLane};
use crate::{DatasetKind, ObjectType, Scenario, Track, TrackCategory, TrackState};

/// Observed steps (5 s at 10 Hz).
pub const OBS_STEPS: usize = 50;
/// Steps to predict (6 s at 10 Hz).
pub const PRED_STEPS: usize = 60;
/// Nominal step rate, Hz.
pub const STEP_HZ: f64 = 10.0;

/// The map file that belongs to a scenario parquet file (same folder, same id).
pub fn map_file_for(parquet: &Path) -> Option<PathBuf> {
    let name = parquet.file_name()?.to_str()?;
    let id = name.strip_prefix("scenario_")?.strip_suffix(".parquet")?;
    Some(parquet.with_file_name(format!("log_map_archive_{id}.json")))
}

/// Reads one scenario and its map (which must exist beside it).
///
/// # Errors
/// Unreadable or malformed parquet or JSON, a missing column, a bad value, no focal
/// track, or a focal track missing at some step.
pub fn read_scenario(parquet: &Path) -> Result<Scenario> {
    let map_path = map_file_for(parquet).ok_or_else(|| {
        SceneError::in_file(
            parquet,
            ErrorKind::Invalid("file name is not scenario_<id>.parquet".into()),
        )
    })?;
    let mut scenario = read_tracks(parquet)?;
    scenario.map = Some(Arc::new(read_map(&map_path, &scenario.city)?));
    Ok(scenario)
}

const COLUMNS: [&str; 13] = [
    "observed",
    "track_id",
    "object_type",
    "object_category",
    "timestep",
    "position_x",
    "position_y",
    "heading",
    "velocity_x",
    "velocity_y",
    "start_timestamp",
    "end_timestamp",
    "num_timestamps",
];
const EXTRA: [&str; 3] = ["scenario_id", "focal_track_id", "city"];

struct RowValues {
    track_id: String,
    object_type: String,
    category: i64,
    timestep: i64,
    x: f64,
    y: f64,
    heading: f64,
    vx: f64,
    vy: f64,
}

fn parquet_err(path: &Path, e: impl std::fmt::Display) -> SceneError {
    SceneError::in_file(path, ErrorKind::Invalid(format!("parquet: {e}")))
}

/// Reads the tracks of a scenario parquet file (no map).
///
/// # Errors
/// As [`read_scenario`], for the parquet part.
pub fn read_tracks(path: &Path) -> Result<Scenario> {
    let file = File::open(path).map_err(|e| SceneError::io(path, &e))?;
    if file.metadata().map(|m| m.len()).unwrap_or(0) == 0 {
        return Err(SceneError::in_file(path, ErrorKind::Empty));
    }
    let reader = SerializedFileReader::new(file).map_err(|e| parquet_err(path, e))?;
    let fields = reader.metadata().file_metadata().schema_descr();
    let names: Vec<String> = fields
        .columns()
        .iter()
        .map(|c| c.name().to_string())
        .collect();
    for name in COLUMNS.iter().chain(&EXTRA) {
        if !names.iter().any(|n| n == name) {
            return Err(SceneError::in_file(
                path,
                ErrorKind::MissingColumn((*name).to_string()),
            ));
        }
    }
    let mut rows: Vec<RowValues> =
        Vec::with_capacity(reader.metadata().file_metadata().num_rows().max(0) as usize);
    let (mut scenario_id, mut focal_id, mut city) = (String::new(), String::new(), String::new());
    let (mut start_ns, mut end_ns, mut num_timestamps) = (0.0, 0.0, 0i64);
    let iter = reader
        .get_row_iter(None)
        .map_err(|e| parquet_err(path, e))?;
    for (k, row) in iter.enumerate() {
        let row = row.map_err(|e| parquet_err(path, e))?;
        let record = format!("row {k}");
        let bad = |column: &str, field: &Field| {
            SceneError::at_record(
                path,
                record.clone(),
                ErrorKind::BadNumber {
                    column: column.to_string(),
                    value: field.to_string(),
                },
            )
        };
        let mut v = RowValues {
            track_id: String::new(),
            object_type: String::new(),
            category: 0,
            timestep: -1,
            x: f64::NAN,
            y: f64::NAN,
            heading: f64::NAN,
            vx: f64::NAN,
            vy: f64::NAN,
        };
        for (name, field) in row.get_column_iter() {
            let float = || match field {
                Field::Double(x) => Ok(*x),
                Field::Float(x) => Ok(f64::from(*x)),
                Field::Long(x) => Ok(*x as f64),
                Field::Int(x) => Ok(f64::from(*x)),
                other => Err(bad(name, other)),
            };
            let int = || match field {
                Field::Long(x) => Ok(*x),
                Field::Int(x) => Ok(i64::from(*x)),
                other => Err(bad(name, other)),
            };
            let text = || match field {
                Field::Str(s) => s.clone(),
                other => other.to_string(),
            };
            match name.as_str() {
                "track_id" => v.track_id = text(),
                "object_type" => v.object_type = text(),
                "object_category" => v.category = int()?,
                "timestep" => v.timestep = int()?,
                "position_x" => v.x = float()?,
                "position_y" => v.y = float()?,
                "heading" => v.heading = float()?,
                "velocity_x" => v.vx = float()?,
                "velocity_y" => v.vy = float()?,
                "scenario_id" if k == 0 => scenario_id = text(),
                "focal_track_id" if k == 0 => focal_id = text(),
                "city" if k == 0 => city = text(),
                "start_timestamp" if k == 0 => start_ns = float()?,
                "end_timestamp" if k == 0 => end_ns = float()?,
                "num_timestamps" if k == 0 => num_timestamps = int()?,
                _ => {}
            }
        }
        for (column, value) in [("position_x", v.x), ("position_y", v.y)] {
            if !value.is_finite() || value.abs() > frenet::MAX_ABS_COORD_M {
                return Err(SceneError::at_record(
                    path,
                    record,
                    ErrorKind::NonFinite {
                        column: column.into(),
                        value,
                    },
                ));
            }
        }
        for (column, value) in [
            ("heading", v.heading),
            ("velocity_x", v.vx),
            ("velocity_y", v.vy),
        ] {
            if !value.is_finite() {
                return Err(SceneError::at_record(
                    path,
                    record,
                    ErrorKind::NonFinite {
                        column: column.into(),
                        value,
                    },
                ));
            }
        }
        rows.push(v);
    }
    if rows.is_empty() {
        return Err(SceneError::in_file(path, ErrorKind::Empty));
    }
    let steps = rows.iter().map(|r| r.timestep).max().unwrap_or(-1) + 1;
    let full = (OBS_STEPS + PRED_STEPS) as i64;
    if num_timestamps != full || (steps != full && steps != OBS_STEPS as i64) {
        return Err(SceneError::in_file(
            path,
            ErrorKind::Truncated(format!(
                "timesteps 0..{} with num_timestamps {num_timestamps}; expected {full} (or {OBS_STEPS} observed in test files)",
                steps - 1
            )),
        ));
    }
    let steps = steps as usize;
    let step_s = (end_ns - start_ns) / 1e9 / (full - 1) as f64;
    if !(step_s.is_finite() && step_s > 0.0 && start_ns.is_finite()) {
        return Err(SceneError::in_file(
            path,
            ErrorKind::Invalid(format!("start/end timestamps {start_ns} / {end_ns} ns")),
        ));
    }
    let timestamps_s: Vec<f64> = (0..steps)
        .map(|k| start_ns / 1e9 + k as f64 * step_s)
        .collect();

    let mut index: HashMap<String, usize> = HashMap::new();
    let mut tracks: Vec<Track> = Vec::new();
    for (k, r) in rows.into_iter().enumerate() {
        let record = || format!("row {k} (track {})", r.track_id);
        let object_type = object_type(&r.object_type).ok_or_else(|| {
            SceneError::at_record(
                path,
                record(),
                ErrorKind::Unknown {
                    what: "object_type",
                    name: r.object_type.clone(),
                },
            )
        })?;
        let category = match (r.track_id.as_str(), r.category) {
            ("AV", _) => TrackCategory::Av,
            (_, 3) => TrackCategory::Focal,
            (_, 2) => TrackCategory::Scored,
            (_, 1) => TrackCategory::Unscored,
            (_, 0) => TrackCategory::Fragment,
            (_, c) => {
                return Err(SceneError::at_record(
                    path,
                    record(),
                    ErrorKind::Invalid(format!("object_category {c} is not 0..3")),
                ));
            }
        };
        if r.timestep < 0 {
            return Err(SceneError::at_record(
                path,
                record(),
                ErrorKind::MissingColumn("timestep".into()),
            ));
        }
        let next = tracks.len();
        let t = *index.entry(r.track_id.clone()).or_insert(next);
        if t == next {
            tracks.push(Track {
                id: r.track_id.clone(),
                object_type,
                category,
                states: vec![None; steps],
            });
        }
        let slot = &mut tracks[t].states[r.timestep as usize];
        if slot.is_some() {
            return Err(SceneError::at_record(
                path,
                record(),
                ErrorKind::Invalid(format!("timestep {} appears twice", r.timestep)),
            ));
        }
        *slot = Some(TrackState {
            position: Point2::new(r.x, r.y),
            heading_rad: Some(r.heading),
            velocity_mps: Some((r.vx, r.vy)),
        });
    }
    let focal = index.get(&focal_id).copied().ok_or_else(|| {
        SceneError::in_file(
            path,
            ErrorKind::Invalid(format!("focal_track_id '{focal_id}' has no rows")),
        )
    })?;
    let missing = steps - tracks[focal].observed_count();
    if missing > 0 {
        return Err(SceneError::in_file(
            path,
            ErrorKind::FocalIncomplete {
                track: focal_id,
                missing,
                steps,
            },
        ));
    }
    Ok(Scenario {
        id: scenario_id,
        dataset: DatasetKind::Av2,
        city,
        source_file: path.to_path_buf(),
        timestamps_s,
        step_hz: STEP_HZ,
        obs_steps: OBS_STEPS,
        pred_steps: PRED_STEPS,
        tracks,
        focal,
        map: None,
    })
}

fn object_type(s: &str) -> Option<ObjectType> {
    Some(match s {
        "vehicle" => ObjectType::Vehicle,
        "bus" => ObjectType::Bus,
        "motorcyclist" => ObjectType::Motorcyclist,
        "cyclist" => ObjectType::Cyclist,
        "pedestrian" => ObjectType::Pedestrian,
        "riderless_bicycle" => ObjectType::RiderlessBicycle,
        "static" => ObjectType::Static,
        "background" => ObjectType::Background,
        "construction" => ObjectType::Construction,
        "unknown" => ObjectType::Unknown,
        _ => return None,
    })
}

#[derive(Deserialize)]
struct MapJson {
    lane_segments: HashMap<String, LaneSegmentJson>,
}

#[derive(Deserialize)]
struct Xyz {
    x: f64,
    y: f64,
}

#[derive(Deserialize)]
struct LaneSegmentJson {
    id: i64,
    is_intersection: bool,
    lane_type: String,
    left_lane_boundary: Vec<Xyz>,
    right_lane_boundary: Vec<Xyz>,
    left_neighbor_id: Option<i64>,
    right_neighbor_id: Option<i64>,
    predecessors: Vec<i64>,
    successors: Vec<i64>,
    #[serde(default)]
    centerline: Option<Vec<Xyz>>,
}

/// Reads a `log_map_archive_<id>.json` lane map. Lanes are ordered by id; a
/// missing `centerline` is computed from the two boundaries ([`midline`]).
///
/// # Errors
/// Unreadable or malformed JSON (with its line), a bad lane, a duplicate id.
pub fn read_map(path: &Path, city: &str) -> Result<LaneMap> {
    let text = std::fs::read_to_string(path).map_err(|e| SceneError::io(path, &e))?;
    if text.trim().is_empty() {
        return Err(SceneError::in_file(path, ErrorKind::Empty));
    }
    let json: MapJson = serde_json::from_str(&text).map_err(|e| {
        SceneError::at_line(path, e.line(), ErrorKind::Invalid(format!("JSON: {e}")))
    })?;
    let mut segments: Vec<LaneSegmentJson> = json.lane_segments.into_values().collect();
    segments.sort_by_key(|s| s.id);
    let points = |v: &[Xyz]| -> Vec<Point2> { v.iter().map(|p| Point2::new(p.x, p.y)).collect() };
    let mut lanes = Vec::with_capacity(segments.len());
    for s in segments {
        let record = || format!("lane segment {}", s.id);
        let lane_type = match s.lane_type.as_str() {
            "VEHICLE" => LaneType::Vehicle,
            "BIKE" => LaneType::Bike,
            "BUS" => LaneType::Bus,
            other => {
                return Err(SceneError::at_record(
                    path,
                    record(),
                    ErrorKind::Unknown {
                        what: "lane_type",
                        name: other.to_string(),
                    },
                ));
            }
        };
        let (left, right) = (
            points(&s.left_lane_boundary),
            points(&s.right_lane_boundary),
        );
        if left.len() < 2 || right.len() < 2 {
            return Err(SceneError::at_record(
                path,
                record(),
                ErrorKind::Invalid("a lane boundary has fewer than 2 points".into()),
            ));
        }
        let centerline = match &s.centerline {
            Some(c) => points(c),
            None => midline(&left, &right),
        };
        lanes.push(RawLane {
            predecessors: s.predecessors,
            successors: s.successors,
            left_neighbor: s.left_neighbor_id,
            right_neighbor: s.right_neighbor_id,
            is_intersection: s.is_intersection,
            lane_type,
            left_boundary: Some(left),
            right_boundary: Some(right),
            ..RawLane::new(s.id, centerline)
        });
    }
    LaneMap::new(city, lanes)
        .map_err(|e| SceneError::in_file(path, ErrorKind::Invalid(e.to_string())))
}
