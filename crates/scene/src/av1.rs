//! Argoverse 1.1 motion forecasting: scenario CSVs and the per-city vector map XML.
//!
//! CSV: `TIMESTAMP,TRACK_ID,OBJECT_TYPE,X,Y,CITY_NAME`, one row per track per
//! timestamp. Steps are the distinct timestamp *values*, sorted (real files are
//! not evenly spaced: mean steps of 0.1–0.27 s occur in the public samples). A
//! file holds 50 steps (20 observed + 30 future) or, in the test split, the 20
//! observed ones. Exactly one `AGENT` (the focal track), present at every step.
//!
//! Map: `pruned_argoverse_<CITY>_<ID>_vector_map.xml`, `node`s then `way`s with
//! `tag`s and `nd` refs; see `shared/formats.md`.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use frenet::Point2;
use rayon::prelude::*;

use crate::error::{ErrorKind, Result, SceneError};
use crate::input::{MAX_FILE_BYTES, read_bytes, read_text, strip_bom};
use crate::map::{LaneMap, RawLane, TurnDirection};
use crate::{DatasetKind, ObjectType, Scenario, Track, TrackCategory, TrackState};

/// Observed steps of an Argoverse 1 scenario (2 s at 10 Hz).
pub const OBS_STEPS: usize = 20;
/// Steps to predict (3 s at 10 Hz).
pub const PRED_STEPS: usize = 30;
/// Nominal step rate, Hz.
pub const STEP_HZ: f64 = 10.0;
/// The CSV header's column names.
pub const COLUMNS: [&str; 6] = [
    "TIMESTAMP",
    "TRACK_ID",
    "OBJECT_TYPE",
    "X",
    "Y",
    "CITY_NAME",
];

/// The CSV header line ([`COLUMNS`] joined by commas, newline included): what
/// writers of Argoverse 1 files (the synthetic benchmark, tests) start with.
pub const CSV_HEADER: &str = "TIMESTAMP,TRACK_ID,OBJECT_TYPE,X,Y,CITY_NAME\n";

/// Largest accepted |coordinate| (metres), as in the transform.
const MAX_ABS_COORD_M: f64 = frenet::MAX_ABS_COORD_M;

/// Lane maps by city, each loaded once and shared by every scenario of its city.
#[derive(Clone, Debug, Default)]
pub struct MapSet {
    maps: HashMap<String, Arc<LaneMap>>,
}

impl MapSet {
    /// Loads every `*_vector_map.xml` in `dir` (in parallel).
    ///
    /// # Errors
    /// The folder cannot be listed, or a map file fails to load.
    pub fn load_dir(dir: &Path) -> Result<Self> {
        let (maps, mut failures) = Self::load_dir_lenient(dir)?;
        match failures.is_empty() {
            true => Ok(maps),
            false => Err(failures.swap_remove(0)),
        }
    }

    /// Like [`MapSet::load_dir`], but a bad map file does not stop the others:
    /// returns the maps that loaded and one error per file that did not (the
    /// scenarios of those cities then fail with "unknown city").
    ///
    /// # Errors
    /// The folder cannot be listed.
    pub fn load_dir_lenient(dir: &Path) -> Result<(Self, Vec<SceneError>)> {
        let entries = std::fs::read_dir(dir).map_err(|e| SceneError::io(dir, &e))?;
        let mut files: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.to_string_lossy().ends_with("_vector_map.xml"))
            .collect();
        files.sort();
        let maps: Vec<Result<LaneMap>> = files.par_iter().map(|f| read_map(f)).collect();
        let mut out = Self::default();
        let mut failures = Vec::new();
        let mut first_file: std::collections::HashMap<String, &Path> = Default::default();
        for (m, file) in maps.into_iter().zip(&files) {
            match m {
                // Two maps of one city: which one the tracks meant is unknown,
                // so the second is a failure, not a silent replacement.
                Ok(m) => match first_file.get(m.city()) {
                    Some(first) => failures.push(SceneError::in_file(
                        file,
                        ErrorKind::Invalid(format!(
                            "a second map of city {}; {} is the first (one map per city)",
                            m.city(),
                            first.display()
                        )),
                    )),
                    None => {
                        first_file.insert(m.city().to_string(), file);
                        out.insert(m);
                    }
                },
                Err(e) => failures.push(e),
            }
        }
        Ok((out, failures))
    }

    /// Adds a map under its city name (replacing any earlier one).
    pub fn insert(&mut self, map: LaneMap) {
        self.maps.insert(map.city().to_string(), Arc::new(map));
    }

    /// The map of `city`.
    pub fn get(&self, city: &str) -> Option<&Arc<LaneMap>> {
        self.maps.get(city)
    }

    /// The cities with a map, sorted.
    pub fn cities(&self) -> Vec<&str> {
        let mut c: Vec<&str> = self.maps.keys().map(String::as_str).collect();
        c.sort_unstable();
        c
    }

    /// Number of maps.
    pub fn len(&self) -> usize {
        self.maps.len()
    }

    /// Whether no map is loaded.
    pub fn is_empty(&self) -> bool {
        self.maps.is_empty()
    }

    fn lookup(&self, file: &Path, city: &str) -> Result<Arc<LaneMap>> {
        self.get(city).cloned().ok_or_else(|| {
            SceneError::in_file(
                file,
                ErrorKind::UnknownCity {
                    city: city.to_string(),
                    known: self.cities().join(","),
                },
            )
        })
    }
}

/// Reads one scenario CSV. With `maps`, the scenario's city must have a map.
///
/// # Errors
/// Any of the bad-input cases, naming the file and line.
pub fn read_scenario(path: &Path, maps: Option<&MapSet>) -> Result<Scenario> {
    let bytes = read_bytes(path, MAX_FILE_BYTES, "a scenario file")?;
    parse_scenario(path, &bytes, maps)
}

pub(crate) fn parse_f64(file: &Path, line: usize, column: &str, text: &str) -> Result<f64> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(v) => Err(SceneError::at_line(
            file,
            line,
            ErrorKind::NonFinite {
                column: column.to_string(),
                value: v,
            },
        )),
        Err(_) => Err(SceneError::at_line(
            file,
            line,
            ErrorKind::BadNumber {
                column: column.to_string(),
                value: text.to_string(),
            },
        )),
    }
}

pub(crate) fn check_coord(file: &Path, line: usize, column: &str, v: f64) -> Result<f64> {
    if v.abs() <= MAX_ABS_COORD_M {
        Ok(v)
    } else {
        Err(SceneError::at_line(
            file,
            line,
            ErrorKind::NonFinite {
                column: column.to_string(),
                value: v,
            },
        ))
    }
}

/// The median spacing of distinct `timestamps` (sorted, seconds) must be within
/// a factor of ten of 10 Hz. Real Argoverse 1 logs are irregular (medians from
/// 0.10 to 0.28 s among the shared samples, single steps from 0.02 to 0.51 s),
/// but timestamps in another unit (milliseconds, nanoseconds) would otherwise
/// load with every speed near zero.
fn check_spacing(path: &Path, timestamps: &[f64]) -> Result<()> {
    let mut steps: Vec<f64> = timestamps.windows(2).map(|w| w[1] - w[0]).collect();
    if steps.is_empty() {
        return Ok(());
    }
    steps.sort_unstable_by(f64::total_cmp);
    let median = steps[steps.len() / 2];
    let nominal = 1.0 / STEP_HZ;
    if (0.1 * nominal..=10.0 * nominal).contains(&median) {
        return Ok(());
    }
    Err(SceneError::in_file(
        path,
        ErrorKind::Invalid(format!(
            "TIMESTAMP steps by {median} (median), not about {nominal} s: Argoverse 1 \
             samples at {STEP_HZ} Hz in seconds (are these timestamps in another unit?)"
        )),
    ))
}

/// Parses a scenario CSV held in memory (`path` only names it in errors and gives the id).
///
/// # Errors
/// As [`read_scenario`].
pub fn parse_scenario(path: &Path, bytes: &[u8], maps: Option<&MapSet>) -> Result<Scenario> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        SceneError::in_file(path, ErrorKind::Invalid(format!("not UTF-8 text: {e}")))
    })?;
    let text = strip_bom(text);
    let mut lines = text.lines().enumerate();
    let header = loop {
        match lines.next() {
            None => return Err(SceneError::in_file(path, ErrorKind::Empty)),
            Some((_, l)) if l.trim().is_empty() => continue,
            Some((_, l)) => break l,
        }
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let mut col = [0usize; 6];
    for (k, name) in COLUMNS.iter().enumerate() {
        col[k] = names.iter().position(|n| n == name).ok_or_else(|| {
            SceneError::at_line(path, 1, ErrorKind::MissingColumn((*name).to_string()))
        })?;
    }
    let width = names.len();

    struct Row {
        t: f64,
        track: usize,
        x: f64,
        y: f64,
        line: usize,
    }
    let mut rows: Vec<Row> = Vec::with_capacity(text.len() / 90);
    let mut track_index: HashMap<&str, usize> = HashMap::new();
    let mut track_info: Vec<(&str, &str)> = Vec::new(); // (id, object type)
    let mut city: Option<&str> = None;
    let mut fields: Vec<&str> = Vec::with_capacity(width);
    for (i, l) in lines {
        let line = i + 1;
        if l.trim().is_empty() {
            continue;
        }
        fields.clear();
        fields.extend(l.split(',').map(str::trim));
        if fields.len() != width {
            let kind = if fields.len() < width {
                ErrorKind::Truncated(format!("{} fields, the header has {width}", fields.len()))
            } else {
                ErrorKind::Invalid(format!("{} fields, the header has {width}", fields.len()))
            };
            return Err(SceneError::at_line(path, line, kind));
        }
        let t = parse_f64(path, line, "TIMESTAMP", fields[col[0]])?;
        let id = fields[col[1]];
        let kind = fields[col[2]];
        if !matches!(kind, "AGENT" | "AV" | "OTHERS") {
            return Err(SceneError::at_line(
                path,
                line,
                ErrorKind::Unknown {
                    what: "OBJECT_TYPE",
                    name: kind.to_string(),
                },
            ));
        }
        let x = check_coord(path, line, "X", parse_f64(path, line, "X", fields[col[3]])?)?;
        let y = check_coord(path, line, "Y", parse_f64(path, line, "Y", fields[col[4]])?)?;
        let c = fields[col[5]];
        match city {
            None => city = Some(c),
            Some(prev) if prev != c => {
                return Err(SceneError::at_line(
                    path,
                    line,
                    ErrorKind::Invalid(format!(
                        "CITY_NAME '{c}' differs from '{prev}' on earlier lines"
                    )),
                ));
            }
            Some(_) => {}
        }
        let next = track_info.len();
        let track = *track_index.entry(id).or_insert(next);
        if track == next {
            track_info.push((id, kind));
        } else if track_info[track].1 != kind {
            return Err(SceneError::at_line(
                path,
                line,
                ErrorKind::Invalid(format!(
                    "track {id} is {kind} here but {} on an earlier line",
                    track_info[track].1
                )),
            ));
        }
        rows.push(Row {
            t,
            track,
            x,
            y,
            line,
        });
    }
    let Some(city) = city else {
        return Err(SceneError::in_file(path, ErrorKind::Empty));
    };

    let mut timestamps: Vec<f64> = rows.iter().map(|r| r.t).collect();
    timestamps.sort_unstable_by(f64::total_cmp);
    timestamps.dedup();
    let steps = timestamps.len();
    if steps != OBS_STEPS && steps != OBS_STEPS + PRED_STEPS {
        let kind = if steps < OBS_STEPS + PRED_STEPS {
            ErrorKind::Truncated(format!(
                "{steps} distinct timestamps, expected {} (train/val) or {OBS_STEPS} (test)",
                OBS_STEPS + PRED_STEPS
            ))
        } else {
            // An outlier is a TIMESTAMP few rows share (every real step has a
            // row of the AGENT and most other tracks): name the rarest (on a
            // tie, one without an AGENT row), at its first line.
            let mut count = vec![(0usize, false, usize::MAX); steps];
            for r in &rows {
                let c = &mut count[timestamps.partition_point(|&t| t < r.t)];
                c.0 += 1;
                c.1 |= track_info[r.track].1 == "AGENT";
                c.2 = c.2.min(r.line);
            }
            let (k, &(n, _, line)) = count
                .iter()
                .enumerate()
                .min_by_key(|&(_, &c)| c)
                .unwrap_or((0, &(0, false, 1)));
            return Err(SceneError::at_line(
                path,
                line,
                ErrorKind::Invalid(format!(
                    "{steps} distinct timestamps, expected at most {}: TIMESTAMP {} (step {} of \
                     {steps}) is on only {n} row(s), first on this line: an outlier?",
                    OBS_STEPS + PRED_STEPS,
                    timestamps[k],
                    k + 1
                )),
            ));
        };
        return Err(SceneError::in_file(path, kind));
    }
    check_spacing(path, &timestamps)?;

    let mut tracks: Vec<Track> = track_info
        .iter()
        .map(|&(id, kind)| {
            let (object_type, category) = match kind {
                "AGENT" => (ObjectType::Vehicle, TrackCategory::Focal),
                "AV" => (ObjectType::Vehicle, TrackCategory::Av),
                _ => (ObjectType::Unknown, TrackCategory::Other),
            };
            Track {
                id: id.to_string(),
                object_type,
                category,
                states: vec![None; steps],
            }
        })
        .collect();
    for r in &rows {
        let step = timestamps.partition_point(|&t| t < r.t);
        let slot = &mut tracks[r.track].states[step];
        if slot.is_some() {
            return Err(SceneError::at_line(
                path,
                r.line,
                ErrorKind::Invalid(format!(
                    "track {} appears twice at TIMESTAMP {}",
                    tracks[r.track].id, r.t
                )),
            ));
        }
        *slot = Some(TrackState {
            position: Point2::new(r.x, r.y),
            heading_rad: None,
            velocity_mps: None,
        });
    }

    let agents: Vec<usize> = (0..tracks.len())
        .filter(|&i| tracks[i].category == TrackCategory::Focal)
        .collect();
    let &[focal] = agents.as_slice() else {
        return Err(SceneError::in_file(
            path,
            ErrorKind::AgentCount(agents.len()),
        ));
    };
    let missing = steps - tracks[focal].observed_count();
    if missing > 0 {
        return Err(SceneError::in_file(
            path,
            ErrorKind::FocalIncomplete {
                track: tracks[focal].id.clone(),
                missing,
                steps,
            },
        ));
    }
    let map = maps.map(|m| m.lookup(path, city)).transpose()?;
    Ok(Scenario {
        id: path
            .file_stem()
            .map_or_else(String::new, |s| s.to_string_lossy().into_owned()),
        dataset: DatasetKind::Av1,
        city: city.to_string(),
        source_file: path.to_path_buf(),
        timestamps_s: timestamps,
        step_hz: STEP_HZ,
        obs_steps: OBS_STEPS,
        pred_steps: PRED_STEPS,
        tracks,
        focal,
        map,
    })
}

/// The tags every way of a vector map has: `predecessor` and `successor` may be
/// absent (no link), these may not.
const REQUIRED_LANE_TAGS: [&str; 5] = [
    "has_traffic_control",
    "turn_direction",
    "is_intersection",
    "l_neighbor_id",
    "r_neighbor_id",
];

/// The city of a map file named `pruned_argoverse_<CITY>_<ID>_vector_map.xml`.
pub fn city_of_map_file(path: &Path) -> Option<String> {
    let name = path.file_name()?.to_str()?;
    let rest = name
        .strip_prefix("pruned_argoverse_")?
        .strip_suffix("_vector_map.xml")?;
    let (city, id) = rest.rsplit_once('_')?;
    (!city.is_empty() && !id.is_empty() && id.bytes().all(|b| b.is_ascii_digit()))
        .then(|| city.to_string())
}

/// Reads one city's vector map XML; the city comes from the file name.
///
/// # Errors
/// The name does not follow the pattern, or any bad-input case in the file.
pub fn read_map(path: &Path) -> Result<LaneMap> {
    let city = city_of_map_file(path).ok_or_else(|| {
        SceneError::in_file(
            path,
            ErrorKind::Invalid(
                "map file name is not pruned_argoverse_<CITY>_<ID>_vector_map.xml".into(),
            ),
        )
    })?;
    let text = read_text(path)?;
    parse_map(path, &text, &city)
}

/// Parses a vector map XML held in memory.
///
/// # Errors
/// Malformed XML, an unknown element or tag key, a bad number, a dangling `nd ref`,
/// a way with fewer than two nodes, or a duplicate node or lane id.
pub fn parse_map(path: &Path, text: &str, city: &str) -> Result<LaneMap> {
    let doc = crate::xml::parse(path, text)?;
    let lines = crate::xml::Lines::new(text);
    let line_of = |n: roxmltree::Node| lines.of(n);
    let mut nodes: HashMap<i64, Point2> = HashMap::new();
    let mut lanes: Vec<RawLane> = Vec::new();
    let mut lane_lines: HashMap<i64, usize> = HashMap::new();
    for el in doc
        .root_element()
        .children()
        .filter(roxmltree::Node::is_element)
    {
        let line = line_of(el);
        let attr = |name: &'static str| {
            el.attribute(name).ok_or_else(|| {
                SceneError::at_line(path, line, ErrorKind::MissingColumn(name.to_string()))
            })
        };
        let int = |name: &'static str, v: &str| {
            v.trim().parse::<i64>().map_err(|_| {
                SceneError::at_line(
                    path,
                    line,
                    ErrorKind::BadNumber {
                        column: name.to_string(),
                        value: v.to_string(),
                    },
                )
            })
        };
        match el.tag_name().name() {
            "node" => {
                let id = int("id", attr("id")?)?;
                let x = check_coord(
                    path,
                    line,
                    "x",
                    parse_f64(path, line, "x", attr("x")?.trim())?,
                )?;
                let y = check_coord(
                    path,
                    line,
                    "y",
                    parse_f64(path, line, "y", attr("y")?.trim())?,
                )?;
                if nodes.insert(id, Point2::new(x, y)).is_some() {
                    return Err(SceneError::at_line(
                        path,
                        line,
                        ErrorKind::DuplicateId {
                            what: "node",
                            id: id.to_string(),
                        },
                    ));
                }
            }
            "way" => {
                let id = int("lane_id", attr("lane_id")?)?;
                let mut lane = RawLane::new(id, Vec::new());
                let mut keys: Vec<&str> = Vec::new();
                for child in el.children().filter(roxmltree::Node::is_element) {
                    let cl = line_of(child);
                    let cattr = |name: &'static str| {
                        child.attribute(name).ok_or_else(|| {
                            SceneError::at_line(
                                path,
                                cl,
                                ErrorKind::MissingColumn(name.to_string()),
                            )
                        })
                    };
                    match child.tag_name().name() {
                        "nd" => {
                            let r = cattr("ref")?;
                            let rid = r.trim().parse::<i64>().map_err(|_| {
                                SceneError::at_line(
                                    path,
                                    cl,
                                    ErrorKind::BadNumber {
                                        column: "ref".into(),
                                        value: r.to_string(),
                                    },
                                )
                            })?;
                            let p = nodes.get(&rid).ok_or_else(|| {
                                SceneError::at_line(
                                    path,
                                    cl,
                                    ErrorKind::Dangling {
                                        what: "nd",
                                        id: rid.to_string(),
                                    },
                                )
                            })?;
                            lane.centerline.push(*p);
                        }
                        "tag" => {
                            let k = cattr("k")?;
                            apply_tag(path, cl, &mut lane, k, cattr("v")?)?;
                            keys.push(k);
                        }
                        other => {
                            return Err(SceneError::at_line(
                                path,
                                cl,
                                ErrorKind::Unknown {
                                    what: "element in way",
                                    name: other.to_string(),
                                },
                            ));
                        }
                    }
                }
                // argoverse-api reads these five of every lane (a KeyError there).
                if let Some(missing) = REQUIRED_LANE_TAGS.iter().find(|k| !keys.contains(k)) {
                    return Err(SceneError::at_line(
                        path,
                        line,
                        ErrorKind::MissingColumn(format!("tag {missing} of lane {id}")),
                    ));
                }
                if lane.centerline.len() < 2 {
                    return Err(SceneError::at_line(
                        path,
                        line,
                        ErrorKind::Invalid(format!(
                            "way lane_id={id} has {} node(s), a lane needs at least 2",
                            lane.centerline.len()
                        )),
                    ));
                }
                if let Some(first) = lane_lines.insert(id, line) {
                    return Err(SceneError::at_line(
                        path,
                        line,
                        ErrorKind::DuplicateId {
                            what: "lane",
                            id: format!("{id} (first on line {first})"),
                        },
                    ));
                }
                lanes.push(lane);
            }
            other => {
                return Err(SceneError::at_line(
                    path,
                    line,
                    ErrorKind::Unknown {
                        what: "element",
                        name: other.to_string(),
                    },
                ));
            }
        }
    }
    LaneMap::new(city, lanes)
        .map_err(|e| SceneError::in_file(path, ErrorKind::Invalid(e.to_string())))
}

fn apply_tag(path: &Path, line: usize, lane: &mut RawLane, k: &str, v: &str) -> Result<()> {
    let bad = |what: &str| {
        SceneError::at_line(
            path,
            line,
            ErrorKind::Invalid(format!("tag '{k}': '{v}' is not {what}")),
        )
    };
    let boolean = || match v {
        "True" => Ok(true),
        "False" => Ok(false),
        _ => Err(bad("True or False")),
    };
    let lane_id = || v.trim().parse::<i64>().map_err(|_| bad("a lane id"));
    let optional_id = || {
        if v == "None" {
            Ok(None)
        } else {
            lane_id().map(Some)
        }
    };
    match k {
        "has_traffic_control" => lane.has_traffic_control = boolean()?,
        "is_intersection" => lane.is_intersection = boolean()?,
        "turn_direction" => {
            lane.turn_direction = match v {
                "NONE" => TurnDirection::None,
                "LEFT" => TurnDirection::Left,
                "RIGHT" => TurnDirection::Right,
                _ => return Err(bad("NONE, LEFT or RIGHT")),
            }
        }
        "l_neighbor_id" => lane.left_neighbor = optional_id()?,
        "r_neighbor_id" => lane.right_neighbor = optional_id()?,
        "predecessor" => lane.predecessors.push(lane_id()?),
        "successor" => lane.successors.push(lane_id()?),
        _ => {
            return Err(SceneError::at_line(
                path,
                line,
                ErrorKind::Unknown {
                    what: "tag key",
                    name: k.to_string(),
                },
            ));
        }
    }
    Ok(())
}
