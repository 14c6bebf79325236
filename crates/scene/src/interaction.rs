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
//!   `<LOCATION>_<split>_c<case>_t0_<track id>`. The test files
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
//! recorded for it.
//!
//! Pedestrian tracks (INTERACTION labels them `pedestrian/bicycle`) are read as
//! [`ObjectType::Pedestrian`] and are never focal.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use frenet::Point2;
use rayon::prelude::*;

use crate::av1::{check_coord, parse_f64};
use crate::commonroad::{MAX_SCENE_STEPS, Scene, WindowOptions, windows, windows_in_steps};
use crate::error::{ErrorKind, Result, SceneError};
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
}

impl LocationMaps {
    /// Loads every `*.osm` in `dir` (in parallel), projected about `origin`; the
    /// file stem is the location. A bad map does not stop the others: returns the
    /// maps that loaded and one error per file that did not.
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
                crate::dataset::check_input_file(f)
                    .and_then(|()| read_map(f, origin, &location))
                    .map_or_else(
                        |e| (location.clone(), Err(e)),
                        |m| (location.clone(), Ok(m)),
                    )
            })
            .collect();
        let mut out = Self {
            dir: dir.to_path_buf(),
            ..Self::default()
        };
        let mut failures = Vec::new();
        for (location, map) in loaded {
            match map {
                Ok(m) => {
                    out.summaries.insert(location.clone(), m.summary);
                    out.maps.insert(location, Arc::new(m.map));
                }
                Err(e) => failures.push(e),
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

/// The median time per frame between consecutive recorded frames of `time`
/// (seconds, `None` for a frame no row has) must be 100 ms (10 Hz) within
/// 25%: a file at another rate (20 Hz: 50 ms) would otherwise fail later with a
/// misleading message, or load with the wrong speeds.
fn check_frame_rate(path: &Path, time: &[Option<f64>], label: &str) -> Result<()> {
    let known: Vec<(usize, f64)> = time
        .iter()
        .enumerate()
        .filter_map(|(k, t)| t.map(|t| (k, t)))
        .collect();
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

/// A parsed track CSV: (case id, its rows) in first-seen order; one entry with
/// case `None` when the file has no `case_id` column.
type Cases = Vec<(Option<i64>, Rows)>;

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

/// Parses one track CSV; `pedestrians` marks a pedestrian file (never focal).
/// Rows are grouped by `case_id` where the file has that column.
fn parse_tracks(path: &Path, text: &str, pedestrians: bool) -> Result<Cases> {
    let mut lines = text.lines().enumerate();
    let Some((_, header)) = lines.find(|(_, l)| !l.trim().is_empty()) else {
        return Err(SceneError::in_file(path, ErrorKind::Empty));
    };
    let names: Vec<&str> = header
        .split(',')
        .map(|c| c.trim().trim_matches('"'))
        .collect();
    let col = |name: &str| names.iter().position(|c| *c == name);
    let need = |name: &str| {
        col(name).ok_or_else(|| SceneError::at_line(path, 1, ErrorKind::MissingColumn(name.into())))
    };
    let (c_id, c_frame, c_time, c_x, c_y) = (
        need("track_id")?,
        need("frame_id")?,
        need("timestamp_ms")?,
        need("x")?,
        need("y")?,
    );
    let (c_type, c_vx, c_vy, c_psi) = (col("agent_type"), col("vx"), col("vy"), col("psi_rad"));
    let c_case = col("case_id");
    let mut cases: Cases = Vec::new();
    if c_case.is_none() {
        cases.push((None, Rows::default()));
    }
    let mut case_slot: HashMap<i64, usize> = HashMap::new();
    let mut fields: Vec<&str> = Vec::with_capacity(names.len());
    for (k, line) in lines {
        let line_no = k + 1;
        if line.trim().is_empty() {
            continue;
        }
        fields.clear();
        fields.extend(line.split(',').map(str::trim));
        if fields.len() != names.len() {
            let counts = format!("{} field(s), the header has {}", fields.len(), names.len());
            return Err(SceneError::at_line(
                path,
                line_no,
                if fields.len() < names.len() {
                    ErrorKind::Truncated(counts)
                } else {
                    // An unquoted comma in a field, or rows of another file.
                    ErrorKind::Invalid(counts)
                },
            ));
        }
        let num = |c: usize, name: &str| parse_f64(path, line_no, name, fields[c]);
        let integer = |c: usize, name: &str| -> Result<i64> {
            let v = num(c, name)?;
            if v.fract() != 0.0 || v.abs() > 1e12 {
                return Err(SceneError::at_line(
                    path,
                    line_no,
                    ErrorKind::Invalid(format!("{name} {v} is not an integer")),
                ));
            }
            Ok(v as i64)
        };
        let frame = integer(c_frame, "frame_id")?;
        let case = c_case.map(|c| integer(c, "case_id")).transpose()?;
        let time_ms = num(c_time, "timestamp_ms")?;
        let x = check_coord(path, line_no, "x", num(c_x, "x")?)?;
        let y = check_coord(path, line_no, "y", num(c_y, "y")?)?;
        let velocity = match (c_vx, c_vy) {
            (Some(a), Some(b)) => Some((num(a, "vx")?, num(b, "vy")?)),
            _ => None,
        };
        let heading = match c_psi {
            Some(c) if !fields[c].is_empty() => Some(num(c, "psi_rad")?),
            _ => None,
        };
        let kind = if pedestrians {
            ObjectType::Pedestrian
        } else {
            match c_type {
                None => ObjectType::Vehicle,
                Some(c) => object_type(fields[c].trim_matches('"')).ok_or_else(|| {
                    SceneError::at_line(
                        path,
                        line_no,
                        ErrorKind::Unknown {
                            what: "agent_type",
                            name: fields[c].trim().to_string(),
                        },
                    )
                })?,
            }
        };
        let out = match case {
            None => &mut cases[0].1,
            Some(c) => {
                let k = *case_slot.entry(c).or_insert(cases.len());
                if k == cases.len() {
                    cases.push((Some(c), Rows::default()));
                }
                &mut cases[k].1
            }
        };
        let id = fields[c_id].trim_matches('"');
        let slot = match out.index.get(id) {
            Some(&i) => i,
            None => {
                out.index.insert(id.to_string(), out.tracks.len());
                out.tracks.push((id.to_string(), kind, Vec::new()));
                out.tracks.len() - 1
            }
        };
        let rows = &mut out.tracks[slot].2;
        if let Some(&(last, _)) = rows.last()
            && frame <= last
        {
            let in_case = case.map_or_else(String::new, |c| format!(" in case {c}"));
            return Err(SceneError::at_line(
                path,
                line_no,
                ErrorKind::Invalid(format!(
                    "frame_id {frame} of track {id}{in_case} does not increase (previous {last})"
                )),
            ));
        }
        rows.push((
            frame,
            TrackState {
                position: Point2::new(x, y),
                heading_rad: heading,
                velocity_mps: velocity,
            },
        ));
        out.times.push((frame, time_ms, line_no));
    }
    Ok(cases)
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

/// Reads a vehicle track file (and its pedestrian file, where there is one) into
/// a scene with its location's map.
///
/// # Errors
/// A location without a map (naming the track file and the expected map), a
/// missing column, a bad number, a row with another number of fields than the
/// header, a `frame_id` that does not increase within a track, frames whose
/// `timestamp_ms` disagree or go back, or a `case_id` column (a
/// prediction-challenge file named as a track file).
pub fn read_scene(path: &Path, maps: Option<&LocationMaps>) -> Result<Scene> {
    let location = location_of(path);
    let map = location_map(path, &location, maps)?;
    let read = |p: &Path, pedestrians: bool| -> Result<Rows> {
        let text = crate::error::read_text(p)?;
        match parse_tracks(p, &text, pedestrians)?.pop() {
            Some((None, rows)) => Ok(rows),
            _ => Err(SceneError::at_line(
                p,
                1,
                ErrorKind::Invalid(
                    "has a case_id column, as prediction-challenge files do: those are read \
                     when named <LOCATION>_train.csv or <LOCATION>_val.csv"
                        .into(),
                ),
            )),
        }
    };
    let mut rows = vec![(path.to_path_buf(), read(path, false)?)];
    let ped = pedestrian_file(path);
    if ped.is_file() {
        crate::dataset::check_input_file(&ped)?;
        rows.push((ped.clone(), read(&ped, true)?));
    }
    let number = stem(path).trim_start_matches("vehicle_tracks_").to_string();
    let benchmark_id = format!("{location}_{number}");
    assemble(path, rows, location, benchmark_id, map, "", None)
}

/// Reads a prediction-challenge file (`<LOCATION>_train.csv`, `_val.csv`) into
/// one scene per case, in file order, each with its location's map.
///
/// # Errors
/// As [`read_scene`]; also a test file (`_obs.csv`, no futures), a file without
/// a `case_id` column, a `case_id` that is not an integer, and a case whose rows
/// span more than [`CASE_FRAMES`] frames.
pub fn read_case_scenes(path: &Path, maps: Option<&LocationMaps>) -> Result<Vec<Scene>> {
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
    let text = crate::error::read_text(path)?;
    let cases = parse_tracks(path, &text, false)?;
    if cases.is_empty() {
        return Err(SceneError::in_file(
            path,
            ErrorKind::Truncated("no track rows".into()),
        ));
    }
    let mut scenes = Vec::with_capacity(cases.len());
    for (case, rows) in cases {
        let Some(case) = case else {
            return Err(SceneError::at_line(
                path,
                1,
                ErrorKind::MissingColumn("case_id".into()),
            ));
        };
        let label = format!("case {case}: ");
        let id = format!("{location}_{split}_c{case}");
        let scene = assemble(
            path,
            vec![(path.to_path_buf(), rows)],
            location.clone(),
            id,
            Arc::clone(&map),
            &label,
            Some(CASE_FRAMES),
        )?;
        scenes.push(scene);
    }
    Ok(scenes)
}

/// One scene from the rows of its files (`label` starts messages about it,
/// e.g. `case 12: `): a time per frame that every row agrees on, at 10 Hz,
/// increasing, and each track's states by step. With `frames`, the scene has
/// exactly that many steps from its first frame (rows spanning more are an
/// error; missing frames at the end are empty).
fn assemble(
    path: &Path,
    rows: Vec<(PathBuf, Rows)>,
    location: String,
    benchmark_id: String,
    map: Arc<LaneMap>,
    label: &str,
    frames: Option<usize>,
) -> Result<Scene> {
    let first = rows
        .iter()
        .flat_map(|(_, r)| r.times.iter().map(|t| t.0))
        .min();
    let last = rows
        .iter()
        .flat_map(|(_, r)| r.times.iter().map(|t| t.0))
        .max();
    let (Some(first), Some(last)) = (first, last) else {
        return Err(SceneError::in_file(
            path,
            ErrorKind::Truncated(format!("{label}no track rows")),
        ));
    };
    let span = usize::try_from(last - first + 1).unwrap_or(usize::MAX);
    let steps = match frames {
        Some(n) if span > n => {
            // The first row past the case's frames.
            let beyond = first.saturating_add(n as i64);
            let line = rows
                .iter()
                .flat_map(|(_, r)| r.times.iter())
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
        Some(n) => n,
        None => span,
    };
    if steps > MAX_SCENE_STEPS {
        return Err(SceneError::in_file(
            path,
            ErrorKind::Invalid(format!(
                "{label}frame_id spans {first}..={last}, too many steps"
            )),
        ));
    }
    // One time per frame; every row of a frame must agree on it.
    let step_s = 1.0 / STEP_HZ;
    let mut time: Vec<Option<f64>> = vec![None; steps];
    for (file, r) in &rows {
        for &(frame, ms, line) in &r.times {
            let k = (frame - first) as usize;
            match time[k] {
                None => time[k] = Some(ms * 1e-3),
                Some(t) if (t - ms * 1e-3).abs() > 1e-6 => {
                    return Err(SceneError::at_line(
                        file,
                        line,
                        ErrorKind::Invalid(format!(
                            "{label}frame {frame} has timestamp_ms {ms}, other rows say {}",
                            t * 1e3
                        )),
                    ));
                }
                Some(_) => {}
            }
        }
    }
    check_frame_rate(path, &time, label)?;
    let mut timestamps_s = Vec::with_capacity(steps);
    let mut previous: Option<f64> = None;
    for (k, t) in time.iter().enumerate() {
        let t = t.unwrap_or_else(|| previous.map_or(k as f64 * step_s, |p| p + step_s));
        if let Some(p) = previous
            && t <= p
        {
            return Err(SceneError::in_file(
                path,
                ErrorKind::Invalid(format!(
                    "{label}timestamp of frame {} ({t} s) does not increase",
                    first + k as i64
                )),
            ));
        }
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
    Ok(Scene {
        dataset: DatasetKind::Interaction,
        benchmark_id,
        city: location,
        step_s,
        timestamps_s,
        map,
        tracks,
        steps,
    })
}

/// Reads a vehicle track file and cuts it into scenarios; a prediction-challenge
/// file gives one window per case (see the module docs; `options` does not apply).
///
/// # Errors
/// As [`read_scene`] or [`read_case_scenes`].
pub fn read_scenarios(
    path: &Path,
    maps: Option<&LocationMaps>,
    options: &WindowOptions,
) -> Result<Vec<Scenario>> {
    if !is_case_file(path) {
        return Ok(windows(&read_scene(path, maps)?, path, options));
    }
    let mut out = Vec::new();
    for scene in read_case_scenes(path, maps)? {
        out.extend(windows_in_steps(
            &scene,
            path,
            CASE_OBS_FRAMES,
            CASE_FRAMES - CASE_OBS_FRAMES,
            CASE_FRAMES,
        ));
    }
    Ok(out)
}
