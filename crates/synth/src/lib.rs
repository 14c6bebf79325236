//! The built-in benchmark: synthetic multi-domain road networks and traffic,
//! written in the **Argoverse 1 format** (scenario CSVs + one vector map XML per
//! network "city") and read back through the same readers as real data.
//!
//! Each network is its own city (`<CODE><index>`, e.g. `RBT0004`), placed at a
//! random orientation within ±5 km of its city origin. Traffic is simulated at
//! 10 Hz ([`traffic`]); each scenario is 50 steps (20 observed + 30 to predict)
//! with one `AGENT` chosen so that its window drives through the family's road
//! feature (curve, connector, ring, ramp), an `AV` (the nearest vehicle present
//! throughout) and `OTHERS`: the other vehicles and the road users of
//! [`users`] (pedestrians, cyclists, parked vehicles).
//!
//! What a real tracker adds is modelled in [`realism`] and on by default, with
//! parameters fitted to real Argoverse 1 data ([`fit`]): correlated tracking
//! noise, irregular timestamps (positions are interpolated to them), and
//! `OTHERS` tracks that start, end and break off mid-scenario. [`Realism::clean`]
//! turns all of it off. The same seed gives byte-identical output.

pub mod fit;
pub mod realism;
pub mod road;
pub mod stats;
pub mod traffic;
pub mod users;

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use common::SplitMix64;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use scene::TurnDirection;

use crate::road::Network;
use crate::traffic::{Pose, STEP_S, simulate};
use frenet::Point2;

pub use crate::realism::Realism;

/// Steps per scenario (Argoverse 1: 20 observed + 30 future).
pub const SCENARIO_STEPS: usize = 50;
/// Steps of the agent's window in which it must be on a feature lane: from here...
const FEATURE_FROM: usize = 12;
/// ...to here.
const FEATURE_TO: usize = 42;
/// Simulated warm-up before any window starts, steps.
const WARMUP_STEPS: usize = 150;
/// Simulated steps per network.
const SIM_STEPS: usize = 650;
/// Networks generated per parallel batch (fixed, so output does not depend on threads).
const BATCH: usize = 16;

/// A road-network family: one kind of road geometry.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Family {
    /// Straight road, 1–4 lanes per direction.
    Straight,
    /// Curve of radius 150–600 m.
    GentleCurve,
    /// Curve of radius 20–80 m, 60–120°.
    SharpCurve,
    /// Two opposite curves.
    SBend,
    /// Roundabout of radius 12–35 m with 3–5 arms.
    Roundabout,
    /// Four-way intersection with left, straight and right connectors.
    FourWay,
    /// T intersection.
    TJunction,
    /// On-ramp merging into a two-lane road.
    OnRamp,
    /// Hairpin (U-turn) of radius 8–15 m.
    Hairpin,
}

impl Family {
    /// Every family, in order.
    pub const ALL: [Family; 9] = [
        Family::Straight,
        Family::GentleCurve,
        Family::SharpCurve,
        Family::SBend,
        Family::Roundabout,
        Family::FourWay,
        Family::TJunction,
        Family::OnRamp,
        Family::Hairpin,
    ];

    /// Name on the command line and in `synth.json`.
    pub fn name(self) -> &'static str {
        match self {
            Family::Straight => "straight",
            Family::GentleCurve => "gentle-curve",
            Family::SharpCurve => "sharp-curve",
            Family::SBend => "s-bend",
            Family::Roundabout => "roundabout",
            Family::FourWay => "four-way",
            Family::TJunction => "t-junction",
            Family::OnRamp => "on-ramp",
            Family::Hairpin => "hairpin",
        }
    }

    /// Three-letter city code.
    pub fn code(self) -> &'static str {
        match self {
            Family::Straight => "STR",
            Family::GentleCurve => "GCV",
            Family::SharpCurve => "SCV",
            Family::SBend => "SBD",
            Family::Roundabout => "RBT",
            Family::FourWay => "XFW",
            Family::TJunction => "TJN",
            Family::OnRamp => "RMP",
            Family::Hairpin => "HPN",
        }
    }
}

impl std::str::FromStr for Family {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Family::ALL
            .into_iter()
            .find(|f| f.name() == s)
            .ok_or_else(|| {
                format!(
                    "unknown family '{s}' (one of: {})",
                    Family::ALL.map(Family::name).join(", ")
                )
            })
    }
}

/// What to generate.
#[derive(Clone, Debug)]
pub struct SynthConfig {
    /// Number of scenarios.
    pub scenarios: usize,
    /// Seed of everything.
    pub seed: u64,
    /// Families, used in turn (network `k` is `families[k % len]`).
    pub families: Vec<Family>,
    /// Scenarios cut from one network's simulation, at most.
    pub scenarios_per_network: usize,
    /// Tracking noise, timing, visibility and other road users
    /// ([`Realism::clean`] for none).
    pub realism: Realism,
}

impl Default for SynthConfig {
    fn default() -> Self {
        Self {
            scenarios: 1000,
            seed: 1,
            families: Family::ALL.to_vec(),
            scenarios_per_network: 12,
            realism: Realism::default(),
        }
    }
}

/// Why generation failed.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// A file could not be written.
    #[error("cannot write {}: {message}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The reason.
        message: String,
    },
    /// The configuration cannot produce scenarios.
    #[error("{0}")]
    Config(String),
}

/// One network's output.
#[derive(Clone, Debug)]
pub struct NetworkOutput {
    /// Its family.
    pub family: Family,
    /// City name.
    pub city: String,
    /// Map file name.
    pub map_file: String,
    /// The map XML.
    pub map_xml: String,
    /// Scenario CSVs, each with its counts of `OTHERS` tracks by kind
    /// (vehicle, pedestrian, cyclist, parked).
    pub scenarios: Vec<(String, [usize; 4])>,
}

/// Counts of one generation run (also written to `synth.json`).
#[derive(Clone, Debug, serde::Serialize)]
pub struct SynthReport {
    /// Generator name.
    pub generator: &'static str,
    /// Crate version.
    pub version: &'static str,
    /// Seed.
    pub seed: u64,
    /// Scenarios written.
    pub scenarios: usize,
    /// Networks (cities, map files) written.
    pub networks: usize,
    /// Per family: networks and scenarios.
    pub families: BTreeMap<&'static str, FamilyCount>,
    /// Steps per scenario, observed steps, step in seconds.
    pub steps: usize,
    /// Observed steps.
    pub obs_steps: usize,
    /// Step, seconds.
    pub step_s: f64,
    /// Whether the realism layer was off (`--clean`).
    pub clean: bool,
    /// Every parameter of the realism layer.
    pub realism: Realism,
    /// `OTHERS` tracks written, by kind (a track lost and found again under a new
    /// id counts twice).
    pub others: BTreeMap<&'static str, usize>,
}

/// Per family, the networks and scenarios written, then the `OTHERS` tracks
/// by kind and whether the realism layer was on: one line each.
impl std::fmt::Display for SynthReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for (name, c) in &self.families {
            writeln!(
                f,
                "  {name:<13} {:>4} networks {:>6} scenarios",
                c.networks, c.scenarios
            )?;
        }
        let others: Vec<String> = self
            .others
            .iter()
            .map(|(k, n)| format!("{n} {k}"))
            .collect();
        writeln!(
            f,
            "  OTHERS tracks: {} ({}); {}",
            self.others.values().sum::<usize>(),
            others.join(", "),
            if self.clean {
                "clean (--clean)"
            } else {
                "realism layer on (synth.json lists its parameters)"
            }
        )
    }
}

/// Per-family counts.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct FamilyCount {
    /// Networks of the family.
    pub networks: usize,
    /// Scenarios from them.
    pub scenarios: usize,
}

fn network_rng(seed: u64, index: usize) -> SplitMix64 {
    let mut mix = SplitMix64::new(seed ^ 0xA076_1D64_78BD_642F);
    for _ in 0..(index % 7) {
        mix.next_u64();
    }
    SplitMix64::new(mix.next_u64() ^ (index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// The vector map XML of a network (Argoverse 1 format). Lane ids are `1_000_000 + index`.
pub fn map_xml(net: &Network) -> String {
    let mut s = String::with_capacity(net.lanes.len() * 2000);
    s.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<NewDataSet>\n");
    let mut node = 0usize;
    let mut ways = String::new();
    let id = |i: usize| 1_000_000 + i;
    let opt = |o: Option<usize>| o.map_or_else(|| "None".to_string(), |i| id(i).to_string());
    let tf = |b: bool| if b { "True" } else { "False" };
    for (i, lane) in net.lanes.iter().enumerate() {
        let _ = writeln!(ways, "<way lane_id=\"{}\">", id(i));
        let _ = writeln!(
            ways,
            "    <tag k=\"has_traffic_control\" v=\"{}\" />",
            tf(lane.traffic_control)
        );
        let turn = match lane.turn {
            TurnDirection::None => "NONE",
            TurnDirection::Left => "LEFT",
            TurnDirection::Right => "RIGHT",
        };
        let _ = writeln!(ways, "    <tag k=\"turn_direction\" v=\"{turn}\" />");
        let _ = writeln!(
            ways,
            "    <tag k=\"is_intersection\" v=\"{}\" />",
            tf(lane.is_intersection)
        );
        let _ = writeln!(
            ways,
            "    <tag k=\"l_neighbor_id\" v=\"{}\" />",
            opt(lane.left)
        );
        let _ = writeln!(
            ways,
            "    <tag k=\"r_neighbor_id\" v=\"{}\" />",
            opt(lane.right)
        );
        for p in &lane.points {
            let _ = write!(s, "<node id=\"{node}\" x=\"");
            push_fixed(&mut s, p.x, 4);
            s.push_str("\" y=\"");
            push_fixed(&mut s, p.y, 4);
            s.push_str("\" />\n");
            let _ = writeln!(ways, "    <nd ref=\"{node}\" />");
            node += 1;
        }
        for &p in &lane.predecessors {
            let _ = writeln!(ways, "    <tag k=\"predecessor\" v=\"{}\" />", id(p));
        }
        for &q in &lane.successors {
            let _ = writeln!(ways, "    <tag k=\"successor\" v=\"{}\" />", id(q));
        }
        ways.push_str("</way>\n");
    }
    s.push_str(&ways);
    s.push_str("</NewDataSet>\n");
    s
}

/// One object's pose at `offset_s` seconds after simulated step `start`,
/// interpolated linearly between the simulated steps around it.
fn pose_at(track: &[Option<(Point2, f64)>], start: usize, offset_s: f64) -> Option<(Point2, f64)> {
    let mut f = offset_s / STEP_S;
    if (f - f.round()).abs() < 1e-6 {
        f = f.round();
    }
    let i = f.floor() as usize;
    let frac = f - i as f64;
    let a = (*track.get(start + i)?)?;
    if frac == 0.0 {
        return Some(a);
    }
    let b = (*track.get(start + i + 1)?)?;
    // Heading change wrapped to (−π, π] (the steps are 0.1 s apart: small).
    let mut dh = (b.1 - a.1) % std::f64::consts::TAU;
    if dh > std::f64::consts::PI {
        dh -= std::f64::consts::TAU;
    } else if dh <= -std::f64::consts::PI {
        dh += std::f64::consts::TAU;
    }
    Some((
        Point2::new(
            a.0.x + frac * (b.0.x - a.0.x),
            a.0.y + frac * (b.0.y - a.0.y),
        ),
        a.1 + frac * dh,
    ))
}

/// Appends `x` with `decimals` (at most 9) digits after the point: `x` rounded to
/// that many decimals, half away from zero. Writing coordinates dominates
/// generation time, and `format!("{:.6}")` is several times slower.
fn push_fixed(out: &mut String, x: f64, decimals: u32) {
    let decimals = decimals.min(9);
    let scale = 10u64.pow(decimals);
    let v = (x * scale as f64).round();
    if !v.is_finite() || v.abs() >= 9.0e18 {
        let _ = write!(out, "{x:.prec$}", prec = decimals as usize);
        return;
    }
    // Digits right to left into a buffer, then one push.
    let mut buf = [0u8; 32];
    let mut at = buf.len();
    let mut put = |d: u8| {
        at -= 1;
        buf[at] = d;
    };
    let v_abs = v.abs() as u64;
    let (mut int, mut frac) = (v_abs / scale, v_abs % scale);
    for _ in 0..decimals {
        put(b'0' + (frac % 10) as u8);
        frac /= 10;
    }
    put(b'.');
    loop {
        put(b'0' + (int % 10) as u8);
        int /= 10;
        if int == 0 {
            break;
        }
    }
    if v < 0.0 {
        put(b'-');
    }
    out.push_str(std::str::from_utf8(&buf[at..]).unwrap_or("0"));
}

/// Track ids of road users start here (vehicles are numbered from 0).
const USER_ID_BASE: usize = 400_000;
/// A fragment `f` of object `id` (a track the tracker lost and found under a new id)
/// is written as id `id + f * FRAGMENT_ID_STEP`.
const FRAGMENT_ID_STEP: usize = 1_000_000;

/// Kinds of `OTHERS` tracks counted in [`SynthReport::others`].
const OTHER_KINDS: [&str; 4] = ["vehicle", "pedestrian", "cyclist", "parked"];

/// One track of a [`CleanScene`].
#[derive(Clone, Debug)]
pub struct SceneTrack {
    /// Object number in the network (vehicles from 0, road users from 400,000).
    pub id: usize,
    /// Argoverse 1 object type: `AV`, `AGENT` or `OTHERS`.
    pub role: &'static str,
    /// Index into (vehicle, pedestrian, cyclist, parked).
    pub kind: usize,
    /// True (centre, heading rad) per frame, `None` where the object does not exist.
    pub poses: Vec<Option<(Point2, f64)>>,
}

/// One scenario cut from a simulation before the tracker model (visibility and
/// noise) is applied: the frame times and every object's true poses.
#[derive(Clone, Debug)]
pub struct CleanScene {
    /// Simulated step of the first frame.
    pub start: usize,
    /// Frame times, seconds after the first frame.
    pub times_s: Vec<f64>,
    /// The `AV` first, the `AGENT` second (both present at every frame), then `OTHERS`.
    pub tracks: Vec<SceneTrack>,
}

/// A simulated network and the scenes cut from it (timing drawn, nothing else).
struct CutNetwork {
    family: Family,
    net: Network,
    scenes: Vec<CleanScene>,
    /// The network's generator, to go on drawing from.
    rng: SplitMix64,
}

fn cut_network(index: usize, config: &SynthConfig) -> CutNetwork {
    let family = config.families[index % config.families.len()];
    let realism = &config.realism;
    let mut rng = network_rng(config.seed, index);
    let net = road::generate(family, &mut rng);
    let rec = simulate(&net, SIM_STEPS, &mut rng);
    let users = users::road_users(&net, &rec, &realism.users, &mut rng);

    // Every object's (centre, heading) per simulated step, vehicles first.
    let vehicles = rec.tracks.len();
    let objects: Vec<Vec<Option<(Point2, f64)>>> = rec
        .tracks
        .iter()
        .map(|t| {
            t.iter()
                .map(|p| p.map(|p| (p.position, p.heading_rad)))
                .collect()
        })
        .chain(users.iter().map(|u| u.poses.clone()))
        .collect();
    let kind_of = |o: usize| {
        if o < vehicles {
            0
        } else {
            match users[o - vehicles].kind {
                users::UserKind::Pedestrian => 1,
                users::UserKind::Cyclist => 2,
                users::UserKind::Parked => 3,
            }
        }
    };
    let object_id = |o: usize| {
        if o < vehicles {
            o
        } else {
            USER_ID_BASE + o - vehicles
        }
    };

    // (window start, agent) pairs whose window drives through a feature lane.
    let mut pairs: Vec<(usize, usize)> = Vec::new();
    for (v, track) in rec.tracks.iter().enumerate() {
        for start in (WARMUP_STEPS..=rec.steps - SCENARIO_STEPS).step_by(10) {
            let window = &track[start..start + SCENARIO_STEPS];
            if window.iter().all(Option::is_some)
                && window[FEATURE_FROM..FEATURE_TO]
                    .iter()
                    .flatten()
                    .any(|p: &Pose| net.lanes[p.lane].feature)
            {
                pairs.push((start, v));
            }
        }
    }
    // Deterministic shuffle, then at most one scenario per agent.
    for i in (1..pairs.len()).rev() {
        let j = rng.range(0, i);
        pairs.swap(i, j);
    }
    let mut used = vec![false; vehicles];
    let mut scenes = Vec::new();
    for (start, agent) in pairs {
        if scenes.len() >= config.scenarios_per_network || used[agent] {
            continue;
        }
        let times = realism.timing.draw(&mut rng, SCENARIO_STEPS);
        let frames_of = |o: usize| -> Vec<Option<(Point2, f64)>> {
            times
                .iter()
                .map(|&t| pose_at(&objects[o], start, t))
                .collect()
        };
        // The agent is present at every frame and on a feature lane in the middle.
        let agent_poses = frames_of(agent);
        let on_feature = times[FEATURE_FROM..FEATURE_TO].iter().any(|&t| {
            rec.tracks[agent]
                .get(start + (t / STEP_S + 1e-6).floor() as usize)
                .copied()
                .flatten()
                .is_some_and(|p| net.lanes[p.lane].feature)
        });
        let Some(Some(a0)) = agent_poses.first().copied() else {
            continue;
        };
        if agent_poses.iter().any(Option::is_none) || !on_feature {
            continue;
        }
        let av = (0..vehicles)
            .filter(|&v| v != agent)
            .filter_map(|v| {
                let poses = frames_of(v);
                let d = poses[0]?.0.distance(a0.0);
                poses.iter().all(Option::is_some).then_some((d, v, poses))
            })
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let Some((_, av, av_poses)) = av else {
            continue;
        };
        used[agent] = true;
        let track = |o: usize, role: &'static str, poses| SceneTrack {
            id: object_id(o),
            role,
            kind: kind_of(o),
            poses,
        };
        let mut tracks = vec![
            track(av, "AV", av_poses),
            track(agent, "AGENT", agent_poses),
        ];
        for o in (0..objects.len()).filter(|&o| o != av && o != agent) {
            let poses = frames_of(o);
            if poses.iter().any(Option::is_some) {
                tracks.push(track(o, "OTHERS", poses));
            }
        }
        scenes.push(CleanScene {
            start,
            times_s: times,
            tracks,
        });
    }
    CutNetwork {
        family,
        net,
        scenes,
        rng,
    }
}

/// The scenes of network `index` before the tracker model, for fitting it ([`fit`]).
pub fn clean_scenes(index: usize, config: &SynthConfig) -> Vec<CleanScene> {
    cut_network(index, config).scenes
}

/// The tracks a tracker reports for `scene`: the AV and the agent whole, each
/// `OTHERS` object split into the fragments [`realism::VisibilityModel`] leaves
/// (fragment `f` of object `id` gets id `id + f·1,000,000`).
pub fn visible_tracks(
    scene: &CleanScene,
    visibility: &realism::VisibilityModel,
    rng: &mut SplitMix64,
) -> Vec<SceneTrack> {
    let av: Vec<Point2> = scene.tracks[0]
        .poses
        .iter()
        .flatten()
        .map(|p| p.0)
        .collect();
    let mut out: Vec<SceneTrack> = scene.tracks[..2].to_vec();
    for t in &scene.tracks[2..] {
        let centres: Vec<Option<Point2>> = t.poses.iter().map(|p| p.map(|p| p.0)).collect();
        let fragments = visibility.apply(rng, &centres, &av);
        let Some(last) = fragments.iter().flatten().copied().max() else {
            continue;
        };
        for f in 0..=last {
            let poses: Vec<Option<(Point2, f64)>> = t
                .poses
                .iter()
                .zip(&fragments)
                .map(|(p, &g)| if g == Some(f) { *p } else { None })
                .collect();
            if poses.iter().any(Option::is_some) {
                out.push(SceneTrack {
                    id: t.id + f as usize * FRAGMENT_ID_STEP,
                    poses,
                    ..t.clone()
                });
            }
        }
    }
    out
}

/// Generates network `index` and cuts its scenarios (CSV text).
pub fn network(index: usize, config: &SynthConfig) -> NetworkOutput {
    let CutNetwork {
        family,
        net,
        scenes,
        mut rng,
    } = cut_network(index, config);
    let realism = &config.realism;
    let city = format!("{}{:04}", family.code(), index);
    let map_file = format!("pruned_argoverse_{city}_{}_vector_map.xml", 10_000 + index);
    let t0 = 315_970_000.0 + 1000.0 * index as f64;
    let mut scenarios = Vec::with_capacity(scenes.len());
    for scene in &scenes {
        let tracks = visible_tracks(scene, &realism.visibility, &mut rng);
        let mut counts = [0usize; 4];
        for t in &tracks[2..] {
            counts[t.kind] += 1;
        }
        let noisy: Vec<Vec<Option<Point2>>> = tracks
            .iter()
            .map(|t| {
                realism
                    .noise
                    .apply(&mut rng, &scene.times_s, &t.poses, t.role == "AV")
            })
            .collect();
        // The id and type columns of each track, formatted once.
        let labels: Vec<String> = tracks
            .iter()
            .map(|t| {
                format!(
                    ",00000000-0000-0000-{:04}-{:012},{},",
                    index % 10_000,
                    t.id,
                    t.role
                )
            })
            .collect();
        let mut csv = String::with_capacity(100_000);
        csv.push_str(scene::av1::CSV_HEADER);
        let mut stamp = String::with_capacity(20);
        for (k, &dt) in scene.times_s.iter().enumerate() {
            stamp.clear();
            push_fixed(&mut stamp, t0 + scene.start as f64 * STEP_S + dt, 7);
            for (label, positions) in labels.iter().zip(&noisy) {
                if let Some(p) = positions[k] {
                    csv.push_str(&stamp);
                    csv.push_str(label);
                    push_fixed(&mut csv, p.x, 6);
                    csv.push(',');
                    push_fixed(&mut csv, p.y, 6);
                    csv.push(',');
                    csv.push_str(&city);
                    csv.push('\n');
                }
            }
        }
        scenarios.push((csv, counts));
    }
    NetworkOutput {
        family,
        city,
        map_file,
        map_xml: map_xml(&net),
        scenarios,
    }
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), SynthError> {
    common::write_atomic(path, bytes).map_err(write_error)
}

/// A generated file: renamed into place, not synced (the dataset is made
/// again, not restored; `synth.json`, written last, is synced).
fn write_unsynced(path: &Path, bytes: &[u8]) -> Result<(), SynthError> {
    common::write_atomic_unsynced(path, bytes).map_err(write_error)
}

fn write_error(e: common::AtomicWriteError) -> SynthError {
    SynthError::Write {
        path: e.path.clone(),
        message: format!("{} failed: {}", e.action, e.source),
    }
}

/// Writes `out/data/<k>.csv`, `out/map_files/*.xml` and `out/synth.json`.
///
/// # Errors
/// A file cannot be written, or the configuration yields no scenarios.
pub fn write_dataset(
    out: &Path,
    config: &SynthConfig,
    progress: bool,
) -> Result<SynthReport, SynthError> {
    if config.families.is_empty() || config.scenarios_per_network == 0 {
        return Err(SynthError::Config(
            "need at least one family and one scenario per network".into(),
        ));
    }
    let (data, maps) = (out.join("data"), out.join("map_files"));
    for d in [&data, &maps] {
        std::fs::create_dir_all(d).map_err(|e| SynthError::Write {
            path: d.clone(),
            message: e.to_string(),
        })?;
    }
    let bar = if progress {
        ProgressBar::new(config.scenarios as u64)
    } else {
        ProgressBar::hidden()
    };
    if let Ok(style) = ProgressStyle::with_template(
        "synth [{bar:40}] {pos}/{len} scenarios ({per_sec}, eta {eta})",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    let mut report = SynthReport {
        generator: "frenetshift-synth",
        version: env!("CARGO_PKG_VERSION"),
        seed: config.seed,
        scenarios: 0,
        networks: 0,
        families: config
            .families
            .iter()
            .map(|f| (f.name(), FamilyCount::default()))
            .collect(),
        steps: SCENARIO_STEPS,
        obs_steps: scene::av1::OBS_STEPS,
        step_s: STEP_S,
        clean: config.realism.is_clean(),
        realism: config.realism.clone(),
        others: OTHER_KINDS.iter().map(|&k| (k, 0)).collect(),
    };
    // Networks are made BATCH at a time on every core; a batch's files are
    // written (in parallel, numbered in network order) while the next batch
    // is made.
    let limit = config.scenarios * 20 + 100;
    let make = |from: usize| -> Vec<NetworkOutput> {
        (from..from + BATCH)
            .into_par_iter()
            .map(|k| network(k, config))
            .collect()
    };
    let mut next = BATCH;
    let mut batch = make(0);
    loop {
        let mut files: Vec<(PathBuf, &[u8])> = Vec::new();
        for net in &batch {
            if report.scenarios >= config.scenarios || net.scenarios.is_empty() {
                continue;
            }
            files.push((maps.join(&net.map_file), net.map_xml.as_bytes()));
            report.networks += 1;
            let count = report.families.entry(net.family.name()).or_default();
            count.networks += 1;
            for (csv, others) in &net.scenarios {
                if report.scenarios >= config.scenarios {
                    break;
                }
                for (kind, n) in OTHER_KINDS.iter().zip(others) {
                    *report.others.entry(kind).or_default() += n;
                }
                files.push((
                    data.join(format!("{}.csv", report.scenarios)),
                    csv.as_bytes(),
                ));
                report.scenarios += 1;
                count.scenarios += 1;
            }
        }
        let done = report.scenarios >= config.scenarios;
        if !done && next > limit {
            return Err(SynthError::Config(format!(
                "only {} scenarios after {next} networks",
                report.scenarios
            )));
        }
        let write = || -> Result<(), SynthError> {
            files.par_iter().try_for_each(|(path, bytes)| {
                write_unsynced(path, bytes)?;
                if path.starts_with(&data) {
                    bar.inc(1);
                }
                Ok(())
            })
        };
        let made = if done {
            write()?;
            None
        } else {
            let (written, made) = rayon::join(write, || make(next));
            written?;
            Some(made)
        };
        drop(files);
        match made {
            Some(m) => {
                batch = m;
                next += BATCH;
            }
            None => break,
        }
    }
    bar.finish_and_clear();
    let json = serde_json::to_string_pretty(&report).map_err(|e| SynthError::Write {
        path: out.join("synth.json"),
        message: e.to_string(),
    })?;
    write_atomic(&out.join("synth.json"), json.as_bytes())?;
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::push_fixed;

    #[test]
    fn fixed_point_writing_matches_format_away_from_ties() {
        let mut rng = common::SplitMix64::new(3);
        for _ in 0..20_000 {
            let x = rng.uniform(-6000.0, 6000.0) * if rng.unit() < 0.1 { 1e-4 } else { 1.0 };
            for d in [6u32, 7] {
                let mut s = String::new();
                push_fixed(&mut s, x, d);
                let want = format!("{x:.prec$}", prec = d as usize);
                // Both round to nearest; they may differ only on a near-tie.
                let (a, b): (f64, f64) = (s.parse().expect("parse"), want.parse().expect("parse"));
                assert!(
                    (a - b).abs() <= 1.01 * 10f64.powi(-(d as i32)),
                    "{x}: {s} vs {want}"
                );
                if s != want {
                    let scaled = (x.abs() * 10f64.powi(d as i32)).fract();
                    assert!((scaled - 0.5).abs() < 1e-3, "{x}: {s} vs {want}");
                }
            }
        }
        let mut s = String::new();
        push_fixed(&mut s, 315_970_012.25, 7);
        assert_eq!(s, "315970012.2500000");
        s.clear();
        push_fixed(&mut s, -0.25, 6);
        assert_eq!(s, "-0.250000");
    }
}
