//! The built-in benchmark: synthetic multi-domain road networks and traffic,
//! written in the **Argoverse 1 format** (scenario CSVs + one vector map XML per
//! network "city") and read back through the same readers as real data.
//!
//! Each network is its own city (`<CODE><index>`, e.g. `RBT0004`), placed at a
//! random orientation within ±5 km of its city origin. Traffic is simulated at
//! 10 Hz ([`traffic`]); each scenario is 50 steps (20 observed + 30 to predict)
//! with one `AGENT` chosen so that its window drives through the family's road
//! feature (curve, connector, ring, ramp), an `AV` (the nearest vehicle present
//! throughout) and `OTHERS`. Recorded positions get Gaussian tracking noise of
//! [`TRACKING_NOISE_M`]. The same seed gives byte-identical output.

pub mod road;
pub mod stats;
pub mod traffic;

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use common::SplitMix64;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use scene::TurnDirection;

use crate::road::Network;
use crate::traffic::{Pose, STEP_S, simulate};

/// Tracking noise added to every recorded coordinate (standard deviation), metres.
pub const TRACKING_NOISE_M: f64 = 0.03;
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
}

impl Default for SynthConfig {
    fn default() -> Self {
        Self {
            scenarios: 1000,
            seed: 1,
            families: Family::ALL.to_vec(),
            scenarios_per_network: 12,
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
    /// Scenario CSVs.
    pub scenarios: Vec<String>,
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
    /// Tracking noise, metres.
    pub tracking_noise_m: f64,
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

fn gaussian(rng: &mut SplitMix64) -> f64 {
    let u1 = rng.unit().max(1e-300);
    let u2 = rng.unit();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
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
            let _ = writeln!(
                s,
                "<node id=\"{node}\" x=\"{:.4}\" y=\"{:.4}\" />",
                p.x, p.y
            );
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

/// Generates network `index` and cuts its scenarios (CSV text).
pub fn network(index: usize, config: &SynthConfig) -> NetworkOutput {
    let family = config.families[index % config.families.len()];
    let mut rng = network_rng(config.seed, index);
    let net = road::generate(family, &mut rng);
    let rec = simulate(&net, SIM_STEPS, &mut rng);
    let city = format!("{}{:04}", family.code(), index);
    let map_file = format!("pruned_argoverse_{city}_{}_vector_map.xml", 10_000 + index);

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
    let mut used = vec![false; rec.tracks.len()];
    let mut scenarios = Vec::new();
    let t0 = 315_970_000.0 + 1000.0 * index as f64;
    for (start, agent) in pairs {
        if scenarios.len() >= config.scenarios_per_network || used[agent] {
            continue;
        }
        let range = start..start + SCENARIO_STEPS;
        let agent_at = |k: usize| rec.tracks[agent][k].map(|p| p.position);
        let av = (0..rec.tracks.len())
            .filter(|&v| v != agent && rec.tracks[v][range.clone()].iter().all(Option::is_some))
            .filter_map(|v| Some((rec.tracks[v][start]?.position.distance(agent_at(start)?), v)))
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
            .map(|x| x.1);
        let Some(av) = av else { continue };
        used[agent] = true;
        let mut order = vec![(av, "AV"), (agent, "AGENT")];
        order.extend(
            (0..rec.tracks.len())
                .filter(|&v| {
                    v != av
                        && v != agent
                        && rec.tracks[v][range.clone()].iter().any(Option::is_some)
                })
                .map(|v| (v, "OTHERS")),
        );
        let mut csv = String::with_capacity(60_000);
        csv.push_str(scene::av1::CSV_HEADER);
        for k in range.clone() {
            let t = t0 + k as f64 * STEP_S;
            for &(v, kind) in &order {
                if let Some(p) = rec.tracks[v][k] {
                    let x = p.position.x + TRACKING_NOISE_M * gaussian(&mut rng);
                    let y = p.position.y + TRACKING_NOISE_M * gaussian(&mut rng);
                    let _ = writeln!(
                        csv,
                        "{t:.7},00000000-0000-0000-{:04}-{:012},{kind},{x:.6},{y:.6},{city}",
                        index % 10_000,
                        v
                    );
                }
            }
        }
        scenarios.push(csv);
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
    common::write_atomic(path, bytes).map_err(|e| SynthError::Write {
        path: e.path.clone(),
        message: format!("{} failed: {}", e.action, e.source),
    })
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
        tracking_noise_m: TRACKING_NOISE_M,
    };
    let mut next = 0usize;
    let limit = config.scenarios * 20 + 100;
    while report.scenarios < config.scenarios {
        if next > limit {
            return Err(SynthError::Config(format!(
                "only {} scenarios after {next} networks",
                report.scenarios
            )));
        }
        let batch: Vec<NetworkOutput> = (next..next + BATCH)
            .into_par_iter()
            .map(|k| network(k, config))
            .collect();
        next += BATCH;
        for net in batch {
            if report.scenarios >= config.scenarios || net.scenarios.is_empty() {
                continue;
            }
            write_atomic(&maps.join(&net.map_file), net.map_xml.as_bytes())?;
            report.networks += 1;
            let count = report.families.entry(net.family.name()).or_default();
            count.networks += 1;
            for csv in &net.scenarios {
                if report.scenarios >= config.scenarios {
                    break;
                }
                write_atomic(
                    &data.join(format!("{}.csv", report.scenarios)),
                    csv.as_bytes(),
                )?;
                report.scenarios += 1;
                count.scenarios += 1;
                bar.inc(1);
            }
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
