//! The INTERACTION dataset, in both of its releases:
//!
//! - **Recorded track files**: `recorded_trackfiles/<LOCATION>/vehicle_tracks_<NNN>.csv`
//!   (and `pedestrian_tracks_<NNN>.csv` beside it, where there is one). A file is
//!   one long scene, cut into windows as CommonRoad scenes are
//!   ([`crate::commonroad::windows`]; default 2 s + 3 s, stride 1 s): one
//!   scenario per (window, vehicle present at every step of it), id
//!   `<LOCATION>_<NNN>_t<first step>_<track id>`.
//! - **Prediction-challenge files** (INTERPRET, the single- and multi-agent
//!   releases): `train/<LOCATION>_train.csv` and `val/<LOCATION>_val.csv`, with a
//!   `case_id` column. Each case is its own short scene of [`CASE_FRAMES`]
//!   frames from its first one (1 s observed, 3 s predicted), frames and track
//!   ids restart per case, and pedestrians are in the same file. A case gives
//!   one window, the challenge's: its first [`CASE_OBS_FRAMES`] frames observed
//!   and the other 30 predicted (`--window` does not apply); one scenario per
//!   vehicle present in every frame of the case, id
//!   `<LOCATION>_<split>_c<case>_t0_<track id>`. The file is read line by line
//!   and each case cut as soon as its rows end, so the rows of a case must be
//!   contiguous (as in the release, which is ordered by `case_id`); a case
//!   that appears again after another is an error at that line. The test files
//!   (`<LOCATION>_obs.csv`) hold observed frames only, no future to score
//!   against: folder listings leave them out, and reading one says so.
//!
//! The location's Lanelet2 map is `maps/<LOCATION>.osm`.
//!
//! Track CSV: columns matched by name from the header, `[case_id,] track_id,
//! frame_id, timestamp_ms, agent_type, x, y, vx, vy, psi_rad, length, width`
//! (older releases have no `agent_type`; pedestrian rows have no `psi_rad`,
//! `length`, `width`; other columns, such as the test files' `track_to_predict`,
//! are ignored). 10 Hz, metres in the map's local frame. Steps are frame ids
//! counted from the scene's first frame; each step's time is the `timestamp_ms`
//! recorded for it. A recorded file is kept as rows (each track by runs of
//! consecutive frames), never as a slot per frame of its span: one far
//! `frame_id` costs one row. A timestamp out of order is blamed on the frame
//! (or row) farther from where the other frames put it, at its line.
//!
//! Pedestrian tracks (INTERACTION labels them `pedestrian/bicycle`) are read as
//! [`ObjectType::Pedestrian`] and are never focal.

use std::collections::HashMap;
use std::io::{BufRead as _, BufReader, Read as _};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use frenet::Point2;
use rayon::prelude::*;

use crate::av1::{check_coord, parse_f64};
use crate::commonroad::{MAX_SCENE_STEPS, Scene, WindowOptions, steps_for, windows_in_steps};
use crate::error::{ErrorKind, Result, SceneError};
use crate::input::{MAX_FILE_BYTES, check_input_file, open_input, strip_bom};
use crate::lanelet2::{GeoOrigin, LaneletSummary, read_map};
use crate::map::LaneMap;
use crate::{DatasetKind, ObjectType, Scenario, Track, TrackCategory, TrackState};

/// Nominal step rate, Hz.
pub const STEP_HZ: f64 = 10.0;

/// Frames a prediction-challenge case observes (1 s at 10 Hz, INTERPRET's
/// split); the rest of the case is predicted.
pub const CASE_OBS_FRAMES: usize = 10;

/// Frames of a prediction-challenge case (4 s at 10 Hz): [`CASE_OBS_FRAMES`]
/// observed, the other 30 predicted. A case whose rows span fewer frames is
/// padded at the end (no vehicle is then in every frame, so it gives no
/// scenario); one that spans more is an error.
pub const CASE_FRAMES: usize = 40;

/// Lanelet2 maps by location, each loaded once and shared by every scenario there.
#[derive(Clone, Debug, Default)]
pub struct LocationMaps {
    /// The folder the maps came from.
    pub dir: PathBuf,
    maps: HashMap<String, Arc<LaneMap>>,
    summaries: HashMap<String, LaneletSummary>,
    /// Locations whose map file failed to load: (the file, why).
    failed: HashMap<String, (PathBuf, String)>,
}

impl LocationMaps {
    /// Loads every `*.osm` in `dir` (in parallel), projected about `origin`; the
    /// file stem is the location. A bad map does not stop the others: returns the
    /// maps that loaded and one error per file that did not. A failed map is
    /// remembered: its location's track files then fail with
    /// [`ErrorKind::MapFailed`] (naming the map and why), the others read on.
    ///
    /// # Errors
    /// The folder cannot be listed.
    pub fn load_dir_lenient(dir: &Path, origin: GeoOrigin) -> Result<(Self, Vec<SceneError>)> {
        let entries = std::fs::read_dir(dir).map_err(|e| SceneError::io(dir, &e))?;
        let mut files: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("osm")))
            .collect();
        files.sort();
        let loaded: Vec<(String, Result<crate::lanelet2::LaneletMap>)> = files
            .par_iter()
            .map(|f| {
                let location = stem(f);
                let map = check_input_file(f).and_then(|()| read_map(f, origin, &location));
                (location, map)
            })
            .collect();
        let mut out = Self {
            dir: dir.to_path_buf(),
            ..Self::default()
        };
        let mut failures = Vec::new();
        for ((location, map), file) in loaded.into_iter().zip(&files) {
            match map {
                Ok(m) => {
                    out.summaries.insert(location.clone(), m.summary);
                    out.maps.insert(location, Arc::new(m.map));
                }
                Err(e) => {
                    out.failed.insert(location, (file.clone(), e.to_string()));
                    failures.push(e);
                }
            }
        }
        Ok((out, failures))
    }

    /// The map of `location`.
    pub fn get(&self, location: &str) -> Option<&Arc<LaneMap>> {
        self.maps.get(location)
    }

    /// What each map held, by location.
    pub fn summaries(&self) -> &HashMap<String, LaneletSummary> {
        &self.summaries
    }

    /// Locations whose map file is in the folder but failed to load, sorted,
    /// with the file and why.
    pub fn failed(&self) -> Vec<(String, PathBuf, String)> {
        let mut v: Vec<(String, PathBuf, String)> = self
            .failed
            .iter()
            .map(|(l, (f, why))| (l.clone(), f.clone(), why.clone()))
            .collect();
        v.sort();
        v
    }

    /// Locations with a map, sorted.
    pub fn locations(&self) -> Vec<String> {
        let mut v: Vec<String> = self.maps.keys().cloned().collect();
        v.sort();
        v
    }
}

fn stem(p: &Path) -> String {
    p.file_stem()
        .map_or_else(String::new, |s| s.to_string_lossy().into_owned())
}

/// Where INTERACTION maps usually are relative to a data folder: `DIR/maps`,
/// `DIR/../maps`, `DIR/../../maps` (the release root holds `maps/` beside
/// `recorded_trackfiles/`).
pub fn find_map_dir(dir: &Path) -> Option<PathBuf> {
    [
        dir.join("maps"),
        dir.join("../maps"),
        dir.join("../../maps"),
    ]
    .into_iter()
    .find(|d| d.is_dir())
}

/// Whether `p` is a vehicle track file (`vehicle_tracks_<NNN>.csv`).
pub fn is_vehicle_track_file(p: &Path) -> bool {
    p.file_name()
        .and_then(|n| n.to_str())
        .is_some_and(|n| n.starts_with("vehicle_tracks_") && n.ends_with(".csv"))
}

/// Whether `p` is named like an INTERACTION track file, vehicle or pedestrian
/// (`vehicle_tracks_*.csv`, `pedestrian_tracks_*.csv`).
pub fn is_track_file(p: &Path) -> bool {
    is_vehicle_track_file(p)
        || p.file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.starts_with("pedestrian_tracks_") && n.ends_with(".csv"))
}

/// The split suffixes of prediction-challenge files, `<LOCATION>_<split>.csv`.
const CASE_SPLITS: [&str; 3] = ["train", "val", "obs"];

/// The (location, split) of a prediction-challenge file
/// (`DR_USA_Intersection_EP0_train.csv` → (`DR_USA_Intersection_EP0`, `train`);
/// splits `train`, `val` and `obs`, the test files); `None` for another name.
pub fn case_file_parts(p: &Path) -> Option<(String, &'static str)> {
    let name = p.file_name()?.to_str()?;
    let stem = name.strip_suffix(".csv")?;
    CASE_SPLITS.iter().find_map(|split| {
        let location = stem.strip_suffix(split)?.strip_suffix('_')?;
        (!location.is_empty()).then(|| (location.to_string(), *split))
    })
}

/// Whether `p` is named like a prediction-challenge file
/// (`<LOCATION>_train.csv`, `<LOCATION>_val.csv`, `<LOCATION>_obs.csv`).
pub fn is_case_file(p: &Path) -> bool {
    case_file_parts(p).is_some()
}

/// Whether `p` is an INTERACTION file with futures to score against: a vehicle
/// track file or a prediction-challenge train / val file. Test files
/// (`_obs.csv`) are not: they are never listed from a folder (a release root
/// holds `test_*/` beside `train/` and `val/`), and reading one names why.
pub fn is_scenario_file(p: &Path) -> bool {
    is_vehicle_track_file(p) || case_file_parts(p).is_some_and(|(_, split)| split != "obs")
}

/// The location of a track file: the name of its folder, or for a
/// prediction-challenge file the name before `_train` / `_val` / `_obs`.
pub fn location_of(path: &Path) -> String {
    if let Some((location, _)) = case_file_parts(path) {
        return location;
    }
    path.parent()
        .and_then(|d| {
            let abs = std::path::absolute(d).ok()?;
            abs.file_name().map(|n| n.to_string_lossy().into_owned())
        })
        .unwrap_or_default()
}

/// One track's rows: id, object type, (frame, state) in file order.
type TrackRows = (String, ObjectType, Vec<(i64, TrackState)>);

/// The rows of one scene (a track file, or one case of a prediction-challenge file).
#[derive(Default)]
struct Rows {
    /// Tracks in first-seen order.
    tracks: Vec<TrackRows>,
    /// Track index by id.
    index: HashMap<String, usize>,
    /// (frame, timestamp_ms, line) of every row.
    times: Vec<(i64, f64, usize)>,
}

impl Rows {
    /// Adds a row to its track; a `frame_id` that does not increase within the
    /// track is an error at the row's line.
    fn push(&mut self, path: &Path, row: Row<'_>) -> Result<()> {
        let slot = match self.index.get(row.id) {
            Some(&i) => i,
            None => {
                self.index.insert(row.id.to_string(), self.tracks.len());
                self.tracks.push((row.id.to_string(), row.kind, Vec::new()));
                self.tracks.len() - 1
            }
        };
        let states = &mut self.tracks[slot].2;
        if let Some(&(last, _)) = states.last()
            && row.frame <= last
        {
            let in_case = row
                .case
                .map_or_else(String::new, |c| format!(" in case {c}"));
            return Err(SceneError::at_line(
                path,
                row.line,
                ErrorKind::Invalid(format!(
                    "frame_id {} of track {}{in_case} does not increase (previous {last})",
                    row.frame, row.id
                )),
            ));
        }
        states.push((row.frame, row.state));
        self.times.push((row.frame, row.time_ms, row.line));
        Ok(())
    }
}

/// The object type of an INTERACTION `agent_type`; `None` for another name.
fn object_type(agent_type: &str) -> Option<ObjectType> {
    Some(match agent_type.trim() {
        "car" => ObjectType::Vehicle,
        "truck" => ObjectType::Truck,
        "bus" => ObjectType::Bus,
        "motorcycle" => ObjectType::Motorcyclist,
        "bicycle" => ObjectType::Cyclist,
        "pedestrian" | "pedestrian/bicycle" => ObjectType::Pedestrian,
        _ => return None,
    })
}

/// A track CSV read line by line (after the input checks, never more than
/// [`MAX_FILE_BYTES`]), without its byte-order mark: memory is
/// one line, whatever the file's size.
struct LineReader {
    path: PathBuf,
    reader: BufReader<std::io::Take<std::fs::File>>,
    buf: String,
    line_no: usize,
    bytes: u64,
}

impl LineReader {
    fn open(path: &Path) -> Result<Self> {
        let cap = MAX_FILE_BYTES;
        let file = open_input(path, cap, "a track file")?;
        Ok(Self {
            path: path.to_path_buf(),
            reader: BufReader::new(file.take(cap.saturating_add(1))),
            buf: String::new(),
            line_no: 0,
            bytes: 0,
        })
    }

    /// The next line: its 1-based number and its text without the line ending.
    fn next_line(&mut self) -> Result<Option<(usize, &str)>> {
        self.buf.clear();
        let at = self.line_no + 1;
        let n = self.reader.read_line(&mut self.buf).map_err(|e| {
            if e.kind() == std::io::ErrorKind::InvalidData {
                SceneError::at_line(&self.path, at, ErrorKind::Invalid("not UTF-8 text".into()))
            } else {
                SceneError::io(&self.path, &e)
            }
        })?;
        if n == 0 {
            return Ok(None);
        }
        self.bytes += n as u64;
        if self.bytes > MAX_FILE_BYTES {
            return Err(SceneError::in_file(
                &self.path,
                ErrorKind::Io(format!(
                    "grew past the limit of {MAX_FILE_BYTES} bytes while being read"
                )),
            ));
        }
        self.line_no = at;
        let mut line = self.buf.as_str();
        if at == 1 {
            line = strip_bom(line);
        }
        if let Some(l) = line.strip_suffix('\n') {
            line = l.strip_suffix('\r').unwrap_or(l);
        }
        Ok(Some((at, line)))
    }

    /// The first non-blank line, parsed as the header.
    fn header(&mut self) -> Result<Columns> {
        let path = self.path.clone();
        loop {
            match self.next_line()? {
                None => return Err(SceneError::in_file(&path, ErrorKind::Empty)),
                Some((_, l)) if l.trim().is_empty() => continue,
                Some((_, l)) => return Columns::from_header(&path, l),
            }
        }
    }
}

/// Where each column of a track CSV is, from its header.
struct Columns {
    width: usize,
    id: usize,
    frame: usize,
    time: usize,
    x: usize,
    y: usize,
    kind: Option<usize>,
    vx: Option<usize>,
    vy: Option<usize>,
    psi: Option<usize>,
    case: Option<usize>,
}

impl Columns {
    fn from_header(path: &Path, header: &str) -> Result<Self> {
        let names: Vec<&str> = header
            .split(',')
            .map(|c| c.trim().trim_matches('"'))
            .collect();
        let col = |name: &str| names.iter().position(|c| *c == name);
        let need = |name: &str| {
            col(name)
                .ok_or_else(|| SceneError::at_line(path, 1, ErrorKind::MissingColumn(name.into())))
        };
        Ok(Self {
            id: need("track_id")?,
            frame: need("frame_id")?,
            time: need("timestamp_ms")?,
            x: need("x")?,
            y: need("y")?,
            kind: col("agent_type"),
            vx: col("vx"),
            vy: col("vy"),
            psi: col("psi_rad"),
            case: col("case_id"),
            width: names.len(),
        })
    }
}

/// One parsed row of a track CSV.
struct Row<'l> {
    case: Option<i64>,
    id: &'l str,
    kind: ObjectType,
    frame: i64,
    time_ms: f64,
    state: TrackState,
    line: usize,
}

/// Parses row `line` (number `line_no`); `pedestrians` marks a pedestrian file.
fn parse_row<'l>(
    path: &Path,
    line_no: usize,
    line: &'l str,
    c: &Columns,
    pedestrians: bool,
) -> Result<Row<'l>> {
    let fields: Vec<&str> = line.split(',').map(str::trim).collect();
    if fields.len() != c.width {
        let counts = format!("{} field(s), the header has {}", fields.len(), c.width);
        return Err(SceneError::at_line(
            path,
            line_no,
            if fields.len() < c.width {
                ErrorKind::Truncated(counts)
            } else {
                // An unquoted comma in a field, or rows of another file.
                ErrorKind::Invalid(counts)
            },
        ));
    }
    let num = |k: usize, name: &str| parse_f64(path, line_no, name, fields[k]);
    let integer = |k: usize, name: &str| -> Result<i64> {
        let v = num(k, name)?;
        if v.fract() != 0.0 || v.abs() > 1e12 {
            return Err(SceneError::at_line(
                path,
                line_no,
                ErrorKind::Invalid(format!("{name} {v} is not an integer")),
            ));
        }
        Ok(v as i64)
    };
    let frame = integer(c.frame, "frame_id")?;
    let case = c.case.map(|k| integer(k, "case_id")).transpose()?;
    let time_ms = num(c.time, "timestamp_ms")?;
    let x = check_coord(path, line_no, "x", num(c.x, "x")?)?;
    let y = check_coord(path, line_no, "y", num(c.y, "y")?)?;
    let velocity = match (c.vx, c.vy) {
        (Some(a), Some(b)) => Some((num(a, "vx")?, num(b, "vy")?)),
        _ => None,
    };
    let heading = match c.psi {
        Some(k) if !fields[k].is_empty() => Some(num(k, "psi_rad")?),
        _ => None,
    };
    let kind = if pedestrians {
        ObjectType::Pedestrian
    } else {
        match c.kind {
            None => ObjectType::Vehicle,
            Some(k) => object_type(fields[k].trim_matches('"')).ok_or_else(|| {
                SceneError::at_line(
                    path,
                    line_no,
                    ErrorKind::Unknown {
                        what: "agent_type",
                        name: fields[k].trim().to_string(),
                    },
                )
            })?,
        }
    };
    Ok(Row {
        case,
        id: fields[c.id].trim_matches('"'),
        kind,
        frame,
        time_ms,
        state: TrackState {
            position: Point2::new(x, y),
            heading_rad: heading,
            velocity_mps: velocity,
        },
        line: line_no,
    })
}

/// Reads every row of a recorded track file (no `case_id` column): O(rows).
fn read_rows(path: &Path, pedestrians: bool) -> Result<Rows> {
    let mut lines = LineReader::open(path)?;
    let columns = lines.header()?;
    if columns.case.is_some() {
        return Err(SceneError::at_line(
            path,
            1,
            ErrorKind::Invalid(
                "has a case_id column, as prediction-challenge files do: those are read \
                 when named <LOCATION>_train.csv or <LOCATION>_val.csv"
                    .into(),
            ),
        ));
    }
    let mut rows = Rows::default();
    while let Some((line_no, line)) = lines.next_line()? {
        if line.trim().is_empty() {
            continue;
        }
        let row = parse_row(path, line_no, line, &columns, pedestrians)?;
        rows.push(path, row)?;
    }
    Ok(rows)
}

/// The case ids already read, as disjoint ranges (`lo..=hi`): one range for
/// the usual increasing ids, so memory does not grow with the number of cases.
#[derive(Default)]
struct SeenCases(std::collections::BTreeMap<i64, i64>);

impl SeenCases {
    fn contains(&self, case: i64) -> bool {
        self.0
            .range(..=case)
            .next_back()
            .is_some_and(|(_, &hi)| case <= hi)
    }

    fn insert(&mut self, case: i64) {
        if self.contains(case) {
            return;
        }
        let below = self
            .0
            .range(..case)
            .next_back()
            .filter(|(_, hi)| **hi == case - 1)
            .map(|(&lo, _)| lo);
        let above = case
            .checked_add(1)
            .and_then(|next| self.0.get(&next).map(|&hi| (next, hi)));
        let lo = below.unwrap_or(case);
        let hi = match above {
            Some((next, hi)) => {
                self.0.remove(&next);
                hi
            }
            None => case,
        };
        self.0.insert(lo, hi);
    }
}

/// Streams a prediction-challenge file case by case: `visit` gets each case's
/// rows as soon as they end, so memory is the largest case, not the file. The
/// rows of a case must be contiguous (the released files are ordered by
/// `case_id`); a case that appears again after another is an error at its line.
fn for_each_case(path: &Path, mut visit: impl FnMut(i64, Rows) -> Result<()>) -> Result<()> {
    let mut lines = LineReader::open(path)?;
    let columns = lines.header()?;
    if columns.case.is_none() {
        return Err(SceneError::at_line(
            path,
            1,
            ErrorKind::MissingColumn("case_id".into()),
        ));
    }
    let mut current: Option<(i64, Rows)> = None;
    let mut seen = SeenCases::default();
    let mut any = false;
    while let Some((line_no, line)) = lines.next_line()? {
        if line.trim().is_empty() {
            continue;
        }
        let row = parse_row(path, line_no, line, &columns, false)?;
        let case = row.case.unwrap_or_default();
        any = true;
        match &mut current {
            Some((c, rows)) if *c == case => rows.push(path, row)?,
            _ => {
                if seen.contains(case) {
                    return Err(SceneError::at_line(
                        path,
                        line_no,
                        ErrorKind::Invalid(format!(
                            "case {case} appears again after other cases: the rows of a case \
                             must be contiguous, as in the released files (sort the file by \
                             case_id)"
                        )),
                    ));
                }
                if let Some((c, rows)) = current.take() {
                    visit(c, rows)?;
                }
                seen.insert(case);
                let mut rows = Rows::default();
                rows.push(path, row)?;
                current = Some((case, rows));
            }
        }
    }
    if let Some((c, rows)) = current.take() {
        visit(c, rows)?;
    }
    if !any {
        return Err(SceneError::in_file(
            path,
            ErrorKind::Truncated("no track rows".into()),
        ));
    }
    Ok(())
}

/// The pedestrian file beside a vehicle track file (`vehicle_tracks_NNN.csv` →
/// `pedestrian_tracks_NNN.csv`), whether or not it exists.
pub fn pedestrian_file(vehicle_file: &Path) -> PathBuf {
    let name = vehicle_file
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    vehicle_file.with_file_name(name.replacen("vehicle_tracks_", "pedestrian_tracks_", 1))
}

/// The map of `location`, for `path`'s error messages.
fn location_map(path: &Path, location: &str, maps: Option<&LocationMaps>) -> Result<Arc<LaneMap>> {
    match maps {
        Some(m) => m.get(location).cloned().ok_or_else(|| {
            if let Some((map, reason)) = m.failed.get(location) {
                return SceneError::in_file(
                    path,
                    ErrorKind::MapFailed {
                        location: location.to_string(),
                        map: map.as_path().into(),
                        reason: reason.as_str().into(),
                    },
                );
            }
            let expected = m.dir.join(format!("{location}.osm"));
            SceneError::in_file(
                path,
                ErrorKind::NoMap {
                    location: location.to_string(),
                    present: expected.is_file(),
                    expected,
                },
            )
        }),
        None => Err(SceneError::in_file(
            path,
            ErrorKind::Invalid(format!(
                "no maps folder: INTERACTION needs maps/{location}.osm in the release root \
                 beside recorded_trackfiles/ (or pass --maps DIR)"
            )),
        )),
    }
}

/// The rows of a vehicle track file and of its pedestrian file, where there is one.
fn recorded_rows(path: &Path) -> Result<Vec<(PathBuf, Rows)>> {
    let mut rows = vec![(path.to_path_buf(), read_rows(path, false)?)];
    let ped = pedestrian_file(path);
    // Anything at that name is read or refused (a FIFO, a device, a dangling
    // link), never skipped.
    if std::fs::symlink_metadata(&ped).is_ok() {
        check_input_file(&ped)?;
        rows.push((ped.clone(), read_rows(&ped, true)?));
    }
    Ok(rows)
}

/// Most state slots (steps × tracks) a dense [`Scene`] of a recorded track file
/// may hold ([`read_scene`]): 2^25, about 1.9 GB. The readers never build one
/// ([`read_scenarios`] is O(rows)).
pub const MAX_DENSE_SLOTS: usize = 1 << 25;

/// Reads a vehicle track file (and its pedestrian file, where there is one) into
/// a dense scene (one state slot per frame of its span for every track) with its
/// location's map. [`read_scenarios`] cuts the same scenarios without it, in
/// memory proportional to the rows.
///
/// # Errors
/// A location without a map (naming the track file and the expected map), a
/// missing column, a bad number, a row with another number of fields than the
/// header, a `frame_id` that does not increase within a track, frames whose
/// `timestamp_ms` disagree or go back (naming the frame at fault and its line),
/// a `case_id` column (a prediction-challenge file named as a track file), or a
/// frame span too long for a dense scene ([`MAX_SCENE_STEPS`],
/// [`MAX_DENSE_SLOTS`]).
pub fn read_scene(path: &Path, maps: Option<&LocationMaps>) -> Result<Scene> {
    let location = location_of(path);
    let map = location_map(path, &location, maps)?;
    let rows = recorded_rows(path)?;
    let timeline = timeline(path, &rows, "", None)?;
    let steps = timeline.span();
    let tracks: usize = rows.iter().map(|(_, r)| r.tracks.len()).sum();
    if steps > MAX_SCENE_STEPS || steps.saturating_mul(tracks) > MAX_DENSE_SLOTS {
        return Err(SceneError::in_file(
            path,
            ErrorKind::Invalid(format!(
                "frame_id spans {}..={}, too many steps for a dense scene of {tracks} tracks",
                timeline.first, timeline.last
            )),
        ));
    }
    let benchmark_id = format!("{location}_{}", file_number(path));
    Ok(dense_scene(
        rows,
        &timeline,
        steps,
        location,
        benchmark_id,
        map,
    ))
}

/// `NNN` of `vehicle_tracks_NNN.csv`.
fn file_number(path: &Path) -> String {
    stem(path).trim_start_matches("vehicle_tracks_").to_string()
}

/// Reads a prediction-challenge file (`<LOCATION>_train.csv`, `_val.csv`) into
/// one scene per case, in file order, each with its location's map. (Every
/// scene is kept: [`read_scenarios`] streams the file case by case instead.)
///
/// # Errors
/// As [`read_scene`]; also a test file (`_obs.csv`, no futures), a file without
/// a `case_id` column, a `case_id` that is not an integer, a case whose rows
/// span more than [`CASE_FRAMES`] frames, and a case whose rows are not
/// contiguous.
pub fn read_case_scenes(path: &Path, maps: Option<&LocationMaps>) -> Result<Vec<Scene>> {
    let mut scenes = Vec::new();
    each_case_scene(path, maps, |scene| {
        scenes.push(scene);
        Ok(())
    })?;
    Ok(scenes)
}

/// Calls `visit` with the scene of each case of a prediction-challenge file, in
/// file order, reading the file once, line by line.
fn each_case_scene(
    path: &Path,
    maps: Option<&LocationMaps>,
    mut visit: impl FnMut(Scene) -> Result<()>,
) -> Result<()> {
    let Some((location, split)) = case_file_parts(path) else {
        return Err(SceneError::in_file(
            path,
            ErrorKind::Invalid(
                "not a prediction-challenge file: expected <LOCATION>_train.csv or _val.csv".into(),
            ),
        ));
    };
    if split == "obs" {
        return Err(SceneError::in_file(
            path,
            ErrorKind::Invalid(
                "an INTERACTION test file (<LOCATION>_obs.csv) holds observed frames only, no \
                 future to score against: read the train and val files"
                    .into(),
            ),
        ));
    }
    let map = location_map(path, &location, maps)?;
    for_each_case(path, |case, rows| {
        let label = format!("case {case}: ");
        let rows = vec![(path.to_path_buf(), rows)];
        let timeline = timeline(path, &rows, &label, Some(CASE_FRAMES))?;
        let scene = dense_scene(
            rows,
            &timeline,
            CASE_FRAMES,
            location.clone(),
            format!("{location}_{split}_c{case}"),
            Arc::clone(&map),
        );
        visit(scene)
    })
}

/// The time of every frame that has rows, checked: every row of a frame agrees
/// on it, frames are about 10 Hz apart, and times increase with frames (frames
/// without rows take the previous frame's time plus one step).
struct Timeline {
    /// First and last frame with a row.
    first: i64,
    last: i64,
    /// (frame, seconds) of each frame with rows, by frame.
    known: Vec<(i64, f64)>,
}

impl Timeline {
    /// Frames from the first to the last with a row.
    fn span(&self) -> usize {
        usize::try_from(self.last - self.first + 1).unwrap_or(usize::MAX)
    }

    /// The time of `frame`, where a row has it.
    fn time_of(&self, frame: i64) -> Option<f64> {
        self.known
            .binary_search_by_key(&frame, |k| k.0)
            .ok()
            .map(|i| self.known[i].1)
    }
}

/// A row whose timestamp disagrees with its frame's: ((file, line), frame, its
/// timestamp_ms, the frame's time in seconds, (file, line) of the row that set it).
type Disagreement = ((usize, usize), i64, f64, f64, (usize, usize));

/// The checked [`Timeline`] of the rows of one scene's files (`label` starts
/// messages, e.g. `case 12: `). With `frames`, rows may span at most that many
/// frames from the first.
fn timeline(
    path: &Path,
    rows: &[(PathBuf, Rows)],
    label: &str,
    frames: Option<usize>,
) -> Result<Timeline> {
    // (frame, file, line, timestamp_ms) of every row, by frame, then file order.
    let mut all: Vec<(i64, usize, usize, f64)> = rows
        .iter()
        .enumerate()
        .flat_map(|(f, (_, r))| {
            r.times
                .iter()
                .map(move |&(frame, ms, line)| (frame, f, line, ms))
        })
        .collect();
    all.sort_unstable_by_key(|a| (a.0, a.1, a.2));
    let (Some(&(first, ..)), Some(&(last, ..))) = (all.first(), all.last()) else {
        return Err(SceneError::in_file(
            path,
            ErrorKind::Truncated(format!("{label}no track rows")),
        ));
    };
    let span = usize::try_from(last - first + 1).unwrap_or(usize::MAX);
    if let Some(n) = frames
        && span > n
    {
        // The first row past the case's frames.
        let beyond = first.saturating_add(n as i64);
        let line = all
            .iter()
            .filter(|t| t.0 >= beyond)
            .map(|t| t.2)
            .min()
            .unwrap_or(1);
        return Err(SceneError::at_line(
            path,
            line,
            ErrorKind::Invalid(format!(
                "{label}frame_id spans {first}..={last}, {span} frames; a case has {n}"
            )),
        ));
    }
    // One time per frame: the first row's (in file order); every other row of
    // the frame must agree. The first disagreeing row in file order is named.
    let mut known: Vec<(i64, f64)> = Vec::new();
    // (file, line) of the row that set each known frame's time.
    let mut set_by: Vec<(usize, usize)> = Vec::new();
    let mut disagree: Option<Disagreement> = None;
    for &(frame, file, line, ms) in &all {
        match known.last() {
            Some(&(f, t)) if f == frame => {
                if (t - ms * 1e-3).abs() > 1e-6 && disagree.is_none_or(|d| (file, line) < d.0) {
                    let by = set_by[set_by.len() - 1];
                    disagree = Some(((file, line), frame, ms, t, by));
                }
            }
            _ => {
                known.push((frame, ms * 1e-3));
                set_by.push((file, line));
            }
        }
    }
    drop(all);
    let step_s = 1.0 / STEP_HZ;
    // Where the other frames put a frame: the median of time - frame × step
    // over the frames with rows, plus the frame's own steps.
    // (Only computed for an error.)
    let expected_s = |frame: i64| {
        let mut offsets: Vec<f64> = known.iter().map(|&(f, t)| t - f as f64 * step_s).collect();
        offsets.sort_unstable_by(f64::total_cmp);
        let offset = offsets.get(offsets.len() / 2).copied().unwrap_or(0.0);
        offset + frame as f64 * step_s
    };
    // Seconds back to timestamp_ms as written (to the microsecond).
    let ms = |t: f64| (t * 1e6).round() / 1e3;
    let place = |file: usize, line: usize, other_file: usize| {
        if file == other_file {
            format!("line {line}")
        } else {
            format!("line {line} of {}", rows[file].0.display())
        }
    };
    if let Some(((file, line), frame, row_ms, t, (by_file, by_line))) = disagree {
        // The row farther from where the other frames put the frame is blamed.
        let expected = expected_s(frame);
        let (blamed, other) = if (t - expected).abs() > (row_ms * 1e-3 - expected).abs() {
            ((by_file, by_line, ms(t)), (file, line, row_ms))
        } else {
            ((file, line, row_ms), (by_file, by_line, ms(t)))
        };
        return Err(SceneError::at_line(
            &rows[blamed.0].0,
            blamed.1,
            ErrorKind::Invalid(format!(
                "{label}frame {frame} has timestamp_ms {} here, other rows say {} ({}); the \
                 other frames put frame {frame} at about {:.0} ms",
                blamed.2,
                other.2,
                place(other.0, other.1, blamed.0),
                ms(expected)
            )),
        ));
    }
    check_frame_rate(path, &known, label)?;
    for i in 1..known.len() {
        let ((fa, ta), (fb, tb)) = (known[i - 1], known[i]);
        // Frames between without rows take ta + one step each.
        let filled = (fb - fa - 1) as f64;
        if tb > ta + filled * step_s {
            continue;
        }
        // Which of the two is out of order: the one farther from where the
        // other frames put it.
        let off = |f: i64, t: f64| (t - expected_s(f)).abs();
        let blame_first = off(fa, ta) > off(fb, tb);
        let (k, frame, t) = if blame_first {
            (i - 1, fa, ta)
        } else {
            (i, fb, tb)
        };
        let (file, line) = set_by[k];
        let expected_ms = ms(expected_s(frame));
        let between = match fb - fa - 1 {
            0 => String::new(),
            n => format!(", {n} frame(s) without rows between"),
        };
        let why = if blame_first {
            format!(
                "{label}timestamp_ms {} of frame {frame} is out of order: frame {fb} after it \
                 has {}{between}",
                ms(t),
                ms(tb)
            )
        } else {
            format!(
                "{label}timestamp_ms {} of frame {frame} is out of order: frame {fa} before it \
                 has {}{between}",
                ms(t),
                ms(ta)
            )
        };
        return Err(SceneError::at_line(
            &rows[file].0,
            line,
            ErrorKind::Invalid(format!(
                "{why} (the other frames put frame {frame} at about {expected_ms:.0} ms, \
                 {STEP_HZ} Hz)"
            )),
        ));
    }
    Ok(Timeline { first, last, known })
}

/// The median time per frame between consecutive recorded frames (`known`:
/// (frame, seconds) of each frame with rows, by frame) must be 100 ms (10 Hz)
/// within 25%: a file at another rate (20 Hz: 50 ms) would otherwise fail later
/// with a misleading message, or load with the wrong speeds.
fn check_frame_rate(path: &Path, known: &[(i64, f64)], label: &str) -> Result<()> {
    let mut per_frame: Vec<f64> = known
        .windows(2)
        .map(|w| (w[1].1 - w[0].1) / (w[1].0 - w[0].0) as f64)
        .collect();
    if per_frame.is_empty() {
        return Ok(());
    }
    per_frame.sort_unstable_by(f64::total_cmp);
    let median = per_frame[per_frame.len() / 2];
    let nominal = 1.0 / STEP_HZ;
    // Times that stand still or go back are reported, by frame, after this.
    if median <= 0.0 || (0.75 * nominal..=1.25 * nominal).contains(&median) {
        return Ok(());
    }
    let advice = if (0.1 * nominal..=10.0 * nominal).contains(&median) {
        format!("resample the file to {STEP_HZ} Hz")
    } else {
        "is timestamp_ms in another unit?".to_string()
    };
    Err(SceneError::in_file(
        path,
        ErrorKind::Invalid(format!(
            "{label}frames are {:.1} ms apart (median): INTERACTION records at {STEP_HZ} Hz \
             ({:.0} ms per frame); {advice}",
            median * 1e3,
            nominal * 1e3
        )),
    ))
}

/// A dense scene of `steps` steps from the timeline's first frame (frames
/// without rows take the previous time plus one step).
fn dense_scene(
    rows: Vec<(PathBuf, Rows)>,
    timeline: &Timeline,
    steps: usize,
    location: String,
    benchmark_id: String,
    map: Arc<LaneMap>,
) -> Scene {
    let step_s = 1.0 / STEP_HZ;
    let first = timeline.first;
    let mut timestamps_s = Vec::with_capacity(steps);
    let mut previous: Option<f64> = None;
    let mut known = timeline.known.iter().peekable();
    for k in 0..steps {
        let frame = first + k as i64;
        let t = match known.peek() {
            Some(&&(f, t)) if f == frame => {
                known.next();
                t
            }
            _ => previous.map_or(k as f64 * step_s, |p| p + step_s),
        };
        timestamps_s.push(t);
        previous = Some(t);
    }
    let mut tracks = Vec::new();
    for (_, r) in rows {
        for (id, object_type, states) in r.tracks {
            let mut by_step = vec![None; steps];
            for (frame, s) in states {
                by_step[(frame - first) as usize] = Some(s);
            }
            tracks.push(Track {
                id,
                object_type,
                category: TrackCategory::Other,
                states: by_step,
            });
        }
    }
    Scene {
        dataset: DatasetKind::Interaction,
        benchmark_id,
        city: location,
        step_s,
        timestamps_s,
        map,
        tracks,
        steps,
    }
}

/// A track stored by runs of consecutive steps: (first step, states).
struct SparseTrack {
    id: String,
    object_type: ObjectType,
    runs: Vec<(usize, Vec<TrackState>)>,
}

impl SparseTrack {
    /// The index of the first run that ends after step `s`.
    fn first_run_after(&self, s: usize) -> usize {
        self.runs
            .partition_point(|(start, st)| start + st.len() <= s)
    }

    /// Whether any state lies in `range`.
    fn present(&self, range: &std::ops::Range<usize>) -> bool {
        self.runs
            .get(self.first_run_after(range.start))
            .is_some_and(|(start, _)| *start < range.end)
    }

    /// Whether one run covers all of `range`.
    fn complete(&self, range: &std::ops::Range<usize>) -> bool {
        self.runs
            .get(self.first_run_after(range.start))
            .is_some_and(|(start, st)| *start <= range.start && start + st.len() >= range.end)
    }

    /// The states of `range`, `None` where the track has none.
    fn states(&self, range: &std::ops::Range<usize>) -> Vec<Option<TrackState>> {
        let mut out = vec![None; range.len()];
        for (start, st) in &self.runs[self.first_run_after(range.start)..] {
            if *start >= range.end {
                break;
            }
            for (k, s) in st.iter().enumerate() {
                let step = start + k;
                if range.contains(&step) {
                    out[step - range.start] = Some(*s);
                }
            }
        }
        out
    }
}

/// Cuts a recorded track file's rows into scenarios exactly as
/// [`crate::commonroad::windows`] cuts its dense [`Scene`], in memory
/// proportional to the rows: windows start every `stride` steps from the first
/// frame, and only windows inside a run of frames that all have rows are
/// looked at (any other window lacks a frame, so no vehicle is present at
/// every step of it).
fn recorded_windows(
    path: &Path,
    rows: Vec<(PathBuf, Rows)>,
    timeline: &Timeline,
    location: &str,
    benchmark_id: &str,
    map: &Arc<LaneMap>,
    options: &WindowOptions,
) -> Vec<Scenario> {
    let step_s = 1.0 / STEP_HZ;
    let obs = steps_for(options.obs_s, step_s);
    let pred = steps_for(options.pred_s, step_s);
    let stride = steps_for(options.stride_s, step_s).max(1);
    let len = obs.saturating_add(pred);
    let first = timeline.first;
    let step_of = |frame: i64| usize::try_from(frame - first).unwrap_or(usize::MAX);
    let mut tracks: Vec<SparseTrack> = Vec::new();
    for (_, r) in rows {
        for (id, object_type, states) in r.tracks {
            let mut runs: Vec<(usize, Vec<TrackState>)> = Vec::new();
            for (frame, s) in states {
                let step = step_of(frame);
                match runs.last_mut() {
                    Some((start, st)) if *start + st.len() == step => st.push(s),
                    _ => runs.push((step, vec![s])),
                }
            }
            tracks.push(SparseTrack {
                id,
                object_type,
                runs,
            });
        }
    }
    // Runs of consecutive frames with rows, as step ranges.
    let mut frame_runs: Vec<(usize, usize)> = Vec::new();
    for &(frame, _) in &timeline.known {
        let step = step_of(frame);
        match frame_runs.last_mut() {
            Some((_, end)) if *end == step => *end = step + 1,
            _ => frame_runs.push((step, step + 1)),
        }
    }
    let mut out = Vec::new();
    for &(run_start, run_end) in &frame_runs {
        let mut start = run_start.div_ceil(stride).saturating_mul(stride);
        while start.checked_add(len).is_some_and(|end| end <= run_end) {
            let range = start..start + len;
            let present: Vec<&SparseTrack> = tracks.iter().filter(|t| t.present(&range)).collect();
            let focal_ok: Vec<bool> = present
                .iter()
                .map(|t| t.object_type.is_vehicle() && t.complete(&range))
                .collect();
            if focal_ok.iter().any(|&ok| ok) {
                let states: Vec<Vec<Option<TrackState>>> =
                    present.iter().map(|t| t.states(&range)).collect();
                let timestamps_s: Vec<f64> = range
                    .clone()
                    .map(|k| timeline.time_of(first + k as i64).unwrap_or(f64::NAN))
                    .collect();
                for f in (0..present.len()).filter(|&f| focal_ok[f]) {
                    let tracks = present
                        .iter()
                        .zip(&states)
                        .enumerate()
                        .map(|(k, (t, st))| Track {
                            id: t.id.clone(),
                            object_type: t.object_type,
                            category: if k == f {
                                TrackCategory::Focal
                            } else {
                                TrackCategory::Other
                            },
                            states: st.clone(),
                        })
                        .collect();
                    out.push(Scenario {
                        id: format!("{benchmark_id}_t{start}_{}", present[f].id),
                        dataset: DatasetKind::Interaction,
                        city: location.to_string(),
                        source_file: path.to_path_buf(),
                        timestamps_s: timestamps_s.clone(),
                        step_hz: 1.0 / step_s,
                        obs_steps: obs,
                        pred_steps: pred,
                        tracks,
                        focal: f,
                        map: Some(Arc::clone(map)),
                    });
                }
            }
            start = start.saturating_add(stride);
        }
    }
    out
}

/// Reads a vehicle track file and cuts it into scenarios; a prediction-challenge
/// file gives one window per case (see the module docs; `options` does not apply).
/// Memory: O(rows) for a recorded track file (however far apart its frames),
/// O(largest case) for a prediction-challenge file, besides the scenarios
/// returned.
///
/// # Errors
/// As [`read_scene`] (except the dense scene's limits) or [`read_case_scenes`].
pub fn read_scenarios(
    path: &Path,
    maps: Option<&LocationMaps>,
    options: &WindowOptions,
) -> Result<Vec<Scenario>> {
    if !is_case_file(path) {
        let location = location_of(path);
        let map = location_map(path, &location, maps)?;
        let rows = recorded_rows(path)?;
        let timeline = timeline(path, &rows, "", None)?;
        let benchmark_id = format!("{location}_{}", file_number(path));
        return Ok(recorded_windows(
            path,
            rows,
            &timeline,
            &location,
            &benchmark_id,
            &map,
            options,
        ));
    }
    let mut out = Vec::new();
    each_case_scene(path, maps, |scene| {
        out.extend(windows_in_steps(
            &scene,
            path,
            CASE_OBS_FRAMES,
            CASE_FRAMES - CASE_OBS_FRAMES,
            CASE_FRAMES,
        ));
        Ok(())
    })?;
    Ok(out)
}
