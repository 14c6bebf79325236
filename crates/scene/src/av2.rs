//! Argoverse 2 motion forecasting: `scenario_<id>.parquet` and, in the same folder,
//! `log_map_archive_<id>.json`.
//!
//! 110 steps at 10 Hz (50 observed + 60 future); test-split files hold the 50
//! observed steps only. The real files' columns differ from the published list:
//! `map_id` and `slice_id` are absent from some; neither is needed here.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use bytes::Bytes;
use frenet::Point2;
use parquet::column::reader::ColumnReader;
use parquet::data_type::ByteArray;
use parquet::file::reader::{FileReader, SerializedFileReader};

use crate::error::{ErrorKind, Result, SceneError};
use crate::geom::midline;
use crate::input::{MAX_AV2_MAP_BYTES, MAX_FILE_BYTES, read_bytes, read_text_at_most};
use crate::json::{JResult, Json};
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

/// One column of a file, all row groups appended; nulls are refused by name and row.
enum Column {
    Float(Vec<f64>),
    Int(Vec<i64>),
    Text(Vec<ByteArray>),
}

/// What a column must hold.
#[derive(Clone, Copy)]
enum Want {
    Float,
    Int,
    Text,
}

fn parquet_err(path: &Path, e: impl std::fmt::Display) -> SceneError {
    let text = e.to_string();
    let hint = if text.contains("Disabled feature at compile time") {
        " (frenetshift reads parquet compressed with snappy, zstd, lz4 or gzip, or uncompressed: re-save the file with one of these)"
    } else {
        ""
    };
    SceneError::in_file(path, ErrorKind::Invalid(format!("parquet: {text}{hint}")))
}

/// Reads column `index` (`name`) of every row group with the typed column reader.
/// With `first_only`, only the first row is read (the per-scenario columns).
fn read_column(
    path: &Path,
    reader: &SerializedFileReader<Bytes>,
    index: usize,
    name: &str,
    want: Want,
    first_only: bool,
) -> Result<Column> {
    let rows = match first_only {
        true => 1,
        false => reader.metadata().file_metadata().num_rows().max(0) as usize,
    };
    let mut out = match want {
        Want::Float => Column::Float(Vec::with_capacity(rows)),
        Want::Int => Column::Int(Vec::with_capacity(rows)),
        Want::Text => Column::Text(Vec::with_capacity(rows)),
    };
    let wrong = |found: &str| {
        SceneError::in_file(
            path,
            ErrorKind::Invalid(format!("column '{name}' holds {found} values")),
        )
    };
    let mut row0 = 0usize;
    let groups = match first_only {
        true => reader.num_row_groups().min(1),
        false => reader.num_row_groups(),
    };
    for g in 0..groups {
        let group = reader.get_row_group(g).map_err(|e| parquet_err(path, e))?;
        let n = match first_only {
            true => group.metadata().num_rows().clamp(0, 1) as usize,
            false => group.metadata().num_rows().max(0) as usize,
        };
        let max_def = group
            .metadata()
            .column(index)
            .column_descr()
            .max_def_level();
        let mut defs: Vec<i16> = Vec::with_capacity(n);
        let column = group
            .get_column_reader(index)
            .map_err(|e| parquet_err(path, e))?;
        macro_rules! read {
            ($reader:expr) => {{
                let mut values = Vec::with_capacity(n);
                let mut r = $reader;
                let (records, _, _) = r
                    .read_records(n, Some(&mut defs), None, &mut values)
                    .map_err(|e| parquet_err(path, e))?;
                if records != n {
                    return Err(SceneError::in_file(
                        path,
                        ErrorKind::Truncated(format!(
                            "column '{name}' has {records} of {n} rows in row group {g}"
                        )),
                    ));
                }
                // Nulls first: `values` holds only the non-null ones, so its
                // indices are rows only when there is none.
                if max_def > 0
                    && let Some(k) = defs.iter().position(|&d| d < max_def)
                {
                    return Err(SceneError::at_record(
                        path,
                        format!("row {}", row0 + k),
                        ErrorKind::BadNumber {
                            column: name.to_string(),
                            value: "null".into(),
                        },
                    ));
                }
                values
            }};
        }
        match (&mut out, column) {
            (Column::Float(v), ColumnReader::DoubleColumnReader(r)) => v.extend(read!(r)),
            (Column::Float(v), ColumnReader::FloatColumnReader(r)) => {
                v.extend(read!(r).into_iter().map(f64::from));
            }
            (Column::Float(v), ColumnReader::Int64ColumnReader(r)) => {
                v.extend(read!(r).into_iter().map(|x| x as f64));
            }
            (Column::Int(v), ColumnReader::Int64ColumnReader(r)) => v.extend(read!(r)),
            (Column::Int(v), ColumnReader::Int32ColumnReader(r)) => {
                v.extend(read!(r).into_iter().map(i64::from));
            }
            (Column::Int(v), ColumnReader::DoubleColumnReader(r)) => {
                // Integers stored as doubles (a pandas round trip through NaN):
                // whole values read, any other is an error at its row.
                for (k, x) in read!(r).into_iter().enumerate() {
                    if x.fract() != 0.0 || x.abs() > 9.0e15 {
                        return Err(SceneError::at_record(
                            path,
                            format!("row {}", row0 + k),
                            ErrorKind::BadNumber {
                                column: name.to_string(),
                                value: x.to_string(),
                            },
                        ));
                    }
                    v.push(x as i64);
                }
            }
            (Column::Float(v), ColumnReader::Int32ColumnReader(r)) => {
                v.extend(read!(r).into_iter().map(f64::from));
            }
            (Column::Text(v), ColumnReader::ByteArrayColumnReader(r)) => v.extend(read!(r)),
            (_, ColumnReader::BoolColumnReader(_)) => return Err(wrong("boolean")),
            (_, ColumnReader::ByteArrayColumnReader(_)) => return Err(wrong("text")),
            (Column::Text(_), _) => return Err(wrong("numeric")),
            _ => return Err(wrong("other")),
        }
        row0 += n;
    }
    Ok(out)
}

/// Every column chunk's byte range must lie within the file: the parquet crate
/// panics on a negative offset or size in corrupt metadata, and a range past the
/// end would fail later with a less useful message.
fn check_chunks(path: &Path, reader: &SerializedFileReader<Bytes>, file_len: u64) -> Result<()> {
    for (g, group) in reader.metadata().row_groups().iter().enumerate() {
        for (c, chunk) in group.columns().iter().enumerate() {
            let start = chunk
                .dictionary_page_offset()
                .unwrap_or(chunk.data_page_offset());
            let len = chunk.compressed_size();
            let inside = u64::try_from(start)
                .ok()
                .zip(u64::try_from(len).ok())
                .and_then(|(a, n)| a.checked_add(n))
                .is_some_and(|end| end <= file_len);
            if !inside {
                return Err(SceneError::in_file(
                    path,
                    ErrorKind::Truncated(format!(
                        "parquet metadata: column chunk {c} of row group {g} claims bytes \
                         {start}+{len} of a {file_len}-byte file"
                    )),
                ));
            }
        }
    }
    Ok(())
}

fn text(b: &ByteArray) -> String {
    String::from_utf8_lossy(b.data()).into_owned()
}

/// Reads the tracks of a scenario parquet file (no map), column by column.
///
/// # Errors
/// As [`read_scenario`], for the parquet part.
pub fn read_tracks(path: &Path) -> Result<Scenario> {
    // One read of the whole file (~100 KB) instead of a seek and read per column chunk.
    let bytes = Bytes::from(read_bytes(path, MAX_FILE_BYTES, "a scenario file")?);
    if bytes.is_empty() {
        return Err(SceneError::in_file(path, ErrorKind::Empty));
    }
    let file_len = bytes.len() as u64;
    let reader = SerializedFileReader::new(bytes).map_err(|e| parquet_err(path, e))?;
    check_chunks(path, &reader, file_len)?;
    let names: Vec<String> = reader
        .metadata()
        .file_metadata()
        .schema_descr()
        .columns()
        .iter()
        .map(|c| c.name().to_string())
        .collect();
    let column_of = |name: &str, want: Want, first_only: bool| -> Result<Column> {
        let index = names
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| SceneError::in_file(path, ErrorKind::MissingColumn(name.to_string())))?;
        read_column(path, &reader, index, name, want, first_only)
    };
    let column = |name: &str, want: Want| column_of(name, want, false);
    for name in COLUMNS.iter().chain(&EXTRA) {
        if !names.iter().any(|n| n == name) {
            return Err(SceneError::in_file(
                path,
                ErrorKind::MissingColumn((*name).to_string()),
            ));
        }
    }
    let float = |name: &str| match column(name, Want::Float)? {
        Column::Float(v) => Ok(v),
        _ => unreachable!("asked for floats"),
    };
    let int = |name: &str| match column(name, Want::Int)? {
        Column::Int(v) => Ok(v),
        _ => unreachable!("asked for integers"),
    };
    let texts = |name: &str| match column(name, Want::Text)? {
        Column::Text(v) => Ok(v),
        _ => unreachable!("asked for text"),
    };
    let track_ids = texts("track_id")?;
    let object_types = texts("object_type")?;
    let categories = int("object_category")?;
    let timesteps = int("timestep")?;
    let (xs, ys) = (float("position_x")?, float("position_y")?);
    let (headings, vxs, vys) = (
        float("heading")?,
        float("velocity_x")?,
        float("velocity_y")?,
    );
    let first = |name: &str, want: Want| column_of(name, want, true);
    let first_text = |name: &str| -> Result<String> {
        match first(name, Want::Text)? {
            Column::Text(v) => Ok(v.first().map(text).unwrap_or_default()),
            _ => unreachable!("asked for text"),
        }
    };
    let first_float = |name: &str| -> Result<f64> {
        match first(name, Want::Float)? {
            Column::Float(v) => Ok(v.first().copied().unwrap_or(0.0)),
            _ => unreachable!("asked for floats"),
        }
    };
    let (scenario_id, focal_id, city) = (
        first_text("scenario_id")?,
        first_text("focal_track_id")?,
        first_text("city")?,
    );
    let start_ns = first_float("start_timestamp")?;
    let end_ns = first_float("end_timestamp")?;
    let num_timestamps = match first("num_timestamps", Want::Int)? {
        Column::Int(v) => v.first().copied().unwrap_or(0),
        _ => unreachable!("asked for integers"),
    };
    let n = track_ids.len();
    for (k, v) in [&xs, &ys].into_iter().enumerate() {
        if let Some(i) = v
            .iter()
            .position(|x| !x.is_finite() || x.abs() > frenet::MAX_ABS_COORD_M)
        {
            return Err(SceneError::at_record(
                path,
                format!("row {i}"),
                ErrorKind::NonFinite {
                    column: ["position_x", "position_y"][k].into(),
                    value: v[i],
                },
            ));
        }
    }
    for (name, v) in [
        ("heading", &headings),
        ("velocity_x", &vxs),
        ("velocity_y", &vys),
    ] {
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(SceneError::at_record(
                path,
                format!("row {i}"),
                ErrorKind::NonFinite {
                    column: name.into(),
                    value: v[i],
                },
            ));
        }
    }
    if n == 0 {
        return Err(SceneError::in_file(path, ErrorKind::Empty));
    }
    let steps = timesteps.iter().copied().max().unwrap_or(-1) + 1;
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

    let mut index: HashMap<&[u8], usize> = HashMap::new();
    let mut last: Option<(&[u8], usize)> = None;
    let mut tracks: Vec<Track> = Vec::new();
    for k in 0..n {
        let track_id = track_ids[k].data();
        let record = || format!("row {k} (track {})", String::from_utf8_lossy(track_id));
        let timestep = timesteps[k];
        if timestep < 0 || timestep >= steps as i64 {
            return Err(SceneError::at_record(
                path,
                record(),
                ErrorKind::Invalid(format!("timestep {timestep} is outside 0..{steps}")),
            ));
        }
        // Rows come grouped by track: hash only where the track changes.
        let next = tracks.len();
        let t = match last {
            Some((id, t)) if id == track_id => t,
            _ => *index.entry(track_id).or_insert(next),
        };
        last = Some((track_id, t));
        if t == next {
            let kind = text(&object_types[k]);
            let object_type = object_type(&kind).ok_or_else(|| {
                SceneError::at_record(
                    path,
                    record(),
                    ErrorKind::Unknown {
                        what: "object_type",
                        name: kind.clone(),
                    },
                )
            })?;
            let category = match (track_id, categories[k]) {
                (b"AV", _) => TrackCategory::Av,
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
            tracks.push(Track {
                id: text(&track_ids[k]),
                object_type,
                category,
                states: vec![None; steps],
            });
        }
        let slot = &mut tracks[t].states[timestep as usize];
        if slot.is_some() {
            return Err(SceneError::at_record(
                path,
                record(),
                ErrorKind::Invalid(format!("timestep {timestep} appears twice")),
            ));
        }
        *slot = Some(TrackState {
            position: Point2::new(xs[k], ys[k]),
            heading_rad: Some(headings[k]),
            velocity_mps: Some((vxs[k], vys[k])),
        });
    }
    let focal = index.get(focal_id.as_bytes()).copied().ok_or_else(|| {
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

/// One `lane_segments` entry, as read.
#[derive(Default)]
struct LaneSegmentJson {
    id: Option<i64>,
    is_intersection: bool,
    lane_type: String,
    left_lane_boundary: Vec<Point2>,
    right_lane_boundary: Vec<Point2>,
    left_neighbor_id: Option<i64>,
    right_neighbor_id: Option<i64>,
    predecessors: Vec<i64>,
    successors: Vec<i64>,
    centerline: Option<Vec<Point2>>,
}

/// `[{"x": .., "y": .., "z": ..}, ...]` into points (`z` is not kept).
fn points(p: &mut Json) -> JResult<Vec<Point2>> {
    let mut out = Vec::with_capacity(16);
    p.array(|p| {
        let (mut x, mut y) = (None, None);
        p.object(|p, key| {
            match key {
                "x" => x = Some(p.number()?),
                "y" => y = Some(p.number()?),
                _ => p.skip()?,
            }
            Ok(())
        })?;
        match (x, y) {
            (Some(x), Some(y)) => {
                out.push(Point2::new(x, y));
                Ok(())
            }
            _ => p.error("a boundary point lacks x or y"),
        }
    })?;
    Ok(out)
}

fn ids(p: &mut Json) -> JResult<Vec<i64>> {
    let mut out = Vec::new();
    p.array(|p| {
        out.push(p.int()?);
        Ok(())
    })?;
    Ok(out)
}

/// The fields every lane segment has (av2-api's `LaneSegment.from_dict` reads
/// each); `centerline` may be absent (it is then computed).
const LANE_SEGMENT_FIELDS: [&str; 11] = [
    "id",
    "is_intersection",
    "lane_type",
    "left_lane_boundary",
    "right_lane_boundary",
    "left_lane_mark_type",
    "right_lane_mark_type",
    "left_neighbor_id",
    "right_neighbor_id",
    "predecessors",
    "successors",
];

fn segment(p: &mut Json) -> JResult<LaneSegmentJson> {
    let mut s = LaneSegmentJson::default();
    let mut has = [false; LANE_SEGMENT_FIELDS.len()];
    p.object(|p, key| {
        if let Some(k) = LANE_SEGMENT_FIELDS.iter().position(|f| *f == key) {
            has[k] = true;
        }
        match key {
            "id" => s.id = Some(p.int()?),
            "is_intersection" => s.is_intersection = p.bool()?,
            "lane_type" => s.lane_type = p.string()?.into_owned(),
            "left_lane_boundary" => s.left_lane_boundary = points(p)?,
            "right_lane_boundary" => s.right_lane_boundary = points(p)?,
            "left_neighbor_id" => s.left_neighbor_id = if p.null() { None } else { Some(p.int()?) },
            "right_neighbor_id" => {
                s.right_neighbor_id = if p.null() { None } else { Some(p.int()?) }
            }
            "predecessors" => s.predecessors = ids(p)?,
            "successors" => s.successors = ids(p)?,
            "centerline" => s.centerline = if p.null() { None } else { Some(points(p)?) },
            _ => p.skip()?,
        }
        Ok(())
    })?;
    match LANE_SEGMENT_FIELDS
        .iter()
        .zip(has)
        .find(|(_, present)| !present)
    {
        Some((field, _)) => p.error(format!("a lane segment lacks the field '{field}'")),
        None => Ok(s),
    }
}

/// Reads a `log_map_archive_<id>.json` lane map. Lanes are ordered by id; a
/// missing `centerline` is computed from the two boundaries ([`midline`]).
///
/// # Errors
/// Not a regular file of at most [`MAX_AV2_MAP_BYTES`] (a FIFO,
/// a device or a link to one is refused before it is opened), unreadable or
/// malformed JSON (with its line), a bad lane, a duplicate id.
pub fn read_map(path: &Path, city: &str) -> Result<LaneMap> {
    let text = read_text_at_most(path, MAX_AV2_MAP_BYTES, "an Argoverse 2 map JSON")?;
    if text.trim().is_empty() {
        return Err(SceneError::in_file(path, ErrorKind::Empty));
    }
    let mut parser = Json::new(&text);
    let mut segments: Vec<LaneSegmentJson> = Vec::new();
    let mut seen_lanes = false;
    let parsed = parser
        .object(|p, key| {
            if key == "lane_segments" {
                seen_lanes = true;
                p.object(|p, _| {
                    segments.push(segment(p)?);
                    Ok(())
                })
            } else {
                p.skip()
            }
        })
        .and_then(|()| parser.end())
        .and_then(|()| match seen_lanes {
            true => Ok(()),
            false => parser.error("no 'lane_segments' field"),
        });
    if let Err(e) = parsed {
        return Err(SceneError::at_line(
            path,
            parser.line_of(e.pos),
            ErrorKind::Invalid(format!("JSON: {} (byte {})", e.message, e.pos)),
        ));
    }
    segments.sort_by_key(|s| s.id);
    let mut lanes = Vec::with_capacity(segments.len());
    for s in segments {
        let id = s.id.unwrap_or_default();
        let record = || format!("lane segment {id}");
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
        let (left, right) = (s.left_lane_boundary, s.right_lane_boundary);
        if left.len() < 2 || right.len() < 2 {
            return Err(SceneError::at_record(
                path,
                record(),
                ErrorKind::Invalid("a lane boundary has fewer than 2 points".into()),
            ));
        }
        let centerline = match s.centerline {
            Some(c) => c,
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
            ..RawLane::new(id, centerline)
        });
    }
    LaneMap::new(city, lanes)
        .map_err(|e| SceneError::in_file(path, ErrorKind::Invalid(e.to_string())))
}
