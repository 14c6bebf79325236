//! The demo: the built-in synthetic benchmark → the domain split → the
//! experiment ([`crate::pipeline::run_experiment`]) in every frame, each step
//! reused when its folder was made by the same config.

use std::path::PathBuf;

use prep::Frame;
use scene::DatasetKind;
use scene::dataset::ReadOptions;

use crate::pipeline::{ExperimentOutcome, ExperimentSpec, run_experiment};
use crate::stamp::{self, Stamp};
use crate::{Benchmark, ExperimentError, Log, Result, io_error};

/// Demo sizes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Profile {
    /// 400 scenarios, 2 epochs (1 for the slow models): under a minute; for CI
    /// and smoke tests (numbers mean little).
    Tiny,
    /// 8,000 scenarios, 10 epochs (fewer for the slow models): about half an
    /// hour on 2 cores.
    Quick,
    /// 40,000 scenarios, 30 epochs.
    Full,
}

/// How much a [`Profile`] generates and trains.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ProfileSize {
    /// Synthetic scenarios generated.
    pub scenarios: usize,
    /// Training epochs of every model without its own
    /// ([`Profile::own_epochs`]).
    pub epochs: usize,
}

impl Profile {
    /// Scenarios generated and epochs trained.
    pub fn size(self) -> ProfileSize {
        let (scenarios, epochs) = match self {
            Profile::Tiny => (400, 2),
            Profile::Quick => (8_000, 10),
            Profile::Full => (40_000, 30),
        };
        ProfileSize { scenarios, epochs }
    }

    /// Its name on the command line (`tiny`, `quick`, `full`).
    pub fn as_str(self) -> &'static str {
        match self {
            Profile::Tiny => "tiny",
            Profile::Quick => "quick",
            Profile::Full => "full",
        }
    }

    /// The models trained for fewer epochs than the others, with their epochs:
    /// the slow ones (HiVT's graph holds every agent even when it trains on
    /// the focal one; WIMP decodes autoregressively and encodes per step), so
    /// that the quick profile fits its time budget (epoch times measured in
    /// `docs/performance.md`).
    pub fn own_epochs(self) -> [(&'static str, usize); 3] {
        match self {
            Profile::Tiny => [("hivt", 1), ("lanegcn", 1), ("wimp", 1)],
            Profile::Quick => [
                ("hivt", HIVT_QUICK_EPOCHS),
                ("lanegcn", LANEGCN_QUICK_EPOCHS),
                ("wimp", WIMP_QUICK_EPOCHS),
            ],
            Profile::Full => [("hivt", 12), ("lanegcn", 20), ("wimp", 12)],
        }
    }

    /// The models whose oracles the demo trains for the shift gap: the fast ones
    /// on the quick profile (a neural model's oracle would double its share of
    /// the budget), every model on the full one.
    pub fn oracle_models(self) -> Vec<String> {
        let models: &[&str] = match self {
            Profile::Tiny => &["nn"],
            Profile::Quick => &["nn", "lstm-ed"],
            Profile::Full => &DEMO_MODELS,
        };
        models.iter().map(|m| (*m).to_string()).collect()
    }

    /// The demo's training config: the shared epochs and seed, the models' own epochs.
    pub fn train_config(self, seed: u64) -> serde_json::Value {
        serde_json::json!({
            "epochs": self.size().epochs,
            "seed": seed,
            "per_model": self
                .own_epochs()
                .iter()
                .map(|&(m, e)| (m.to_string(), serde_json::json!({"epochs": e})))
                .collect::<serde_json::Map<_, _>>(),
        })
    }
}

/// The models and frames of the demo.
pub const DEMO_MODELS: [&str; 5] = ["nn", "lstm-ed", "hivt", "lanegcn", "wimp"];

/// The demo's frames: the paper's three ([`Frame::ALL`]), then Frenét+ with a
/// learned route choice ([`Frame::FrenetRoutes`]) as a separate row.
pub const DEMO_FRAMES: [Frame; 4] = [
    Frame::Cartesian,
    Frame::Frenet,
    Frame::ArgoNt,
    Frame::FrenetRoutes,
];

/// HiVT's epochs in the quick profile (at its batch of 8).
const HIVT_QUICK_EPOCHS: usize = 8;

/// LaneGCN's epochs in the quick profile.
const LANEGCN_QUICK_EPOCHS: usize = 6;

/// WIMP's epochs in the quick profile.
const WIMP_QUICK_EPOCHS: usize = 4;

/// What [`run_demo`] runs.
#[derive(Clone, Debug)]
pub struct DemoSpec {
    /// Output folder: `synth/`, `bench/`, `report/`.
    pub out: PathBuf,
    /// Size of the run.
    pub profile: Profile,
    /// Seed of the synthetic data, the split and training.
    pub seed: u64,
    /// Rebuild a step whose folder was made by another config (else refuse).
    pub overwrite: bool,
    /// Generate the benchmark without its realism layer
    /// ([`synth::Realism::clean`]).
    pub clean: bool,
    /// Models that also train an oracle for the shift gap, beside
    /// [`Profile::oracle_models`].
    pub extra_oracles: Vec<String>,
}

/// The whole pipeline on the built-in synthetic benchmark: generate it into
/// `out/synth`, split it into 10 domains in `out/bench`, train and evaluate
/// [`DEMO_MODELS`] in every frame into `out/report`. Each step is reused only
/// when its folder was made by the same config ([`crate::stamp`]); a different
/// one is refused, or rebuilt with `overwrite`.
///
/// # Errors
/// A folder made by another config (without `overwrite`), or any step's failure.
pub fn run_demo(demo: &DemoSpec, log: Log<'_>) -> Result<ExperimentOutcome> {
    let DemoSpec {
        out,
        profile,
        seed,
        overwrite,
        clean,
        extra_oracles,
    } = demo;
    let (profile, seed, overwrite) = (*profile, *seed, *overwrite);
    let ProfileSize { scenarios, epochs } = profile.size();
    let synth_dir = out.join("synth");
    let bench = out.join("bench");
    // A split whose scenario files changed since it pinned them is never reused:
    // refused, or (with `overwrite`) generated and split again.
    if bench.join("manifest.json").is_file()
        && let Err(e) = Benchmark::open(&bench)
    {
        if !overwrite {
            return Err(e);
        }
        log(&format!("{e}\n--overwrite: generating and splitting again"));
        for dir in [&synth_dir, &bench] {
            std::fs::remove_dir_all(dir)
                .map_err(|e| io_error(dir, format!("cannot remove: {e}")))?;
        }
    }
    let synth_config = synth::SynthConfig {
        scenarios,
        seed,
        realism: if *clean {
            synth::Realism::clean()
        } else {
            synth::Realism::default()
        },
        ..synth::SynthConfig::default()
    };
    let synth_stamp = stamp::synth_stamp(&synth_config);
    stamp::prepare(&synth_dir, &synth_stamp, overwrite)?;
    if synth_dir.join("synth.json").is_file() {
        log(&format!(
            "[1/4] synthetic benchmark: {} exists (same config), reused",
            synth_dir.display()
        ));
    } else {
        log(&format!(
            "[1/4] generating {scenarios} synthetic scenarios -> {}",
            synth_dir.display()
        ));
        synth::write_dataset(&synth_dir, &synth_config, true)?;
    }
    let split_config = shift::SplitConfig {
        seed,
        ..shift::SplitConfig::default()
    };
    // `manifest: 3`: manifests with folds of the unseen domains (shift gap, 2)
    // and pinned scenario files (3).
    let split_stamp = Stamp::new(
        "split",
        serde_json::json!({"data": synth_stamp.config, "split": split_config, "manifest": 3}),
    );
    stamp::prepare(&bench, &split_stamp, overwrite)?;
    if bench.join("manifest.json").is_file() {
        log(&format!(
            "[2/4] domain split: {} exists (same config), reused",
            bench.display()
        ));
    } else {
        log(&format!(
            "[2/4] 21 road features -> PCA -> K-Means (10 domains) -> {}",
            bench.display()
        ));
        let data = synth_dir.join("data");
        let read = ReadOptions::for_dir(&data, DatasetKind::Av1, None)?;
        let (records, failures) = crate::dataset::collect_records(&data, DatasetKind::Av1, &read)?;
        if !failures.is_empty() {
            return Err(ExperimentError::Data(format!(
                "{} synthetic files failed to load, first: {} ({})",
                failures.len(),
                failures[0].0,
                failures[0].1
            )));
        }
        let (manifest, _) = crate::dataset::write_bench(
            records,
            &split_config,
            shift::ReadSpec::default(),
            &bench,
        )?;
        log(report::tables::table1_markdown(&manifest).trim_end());
    }
    log(&format!(
        "[3/4] training and evaluating {} in {} frames",
        DEMO_MODELS.join(", "),
        DEMO_FRAMES.len()
    ));
    let spec = ExperimentSpec {
        bench,
        out: out.join("report"),
        models: DEMO_MODELS.iter().map(|m| (*m).to_string()).collect(),
        frames: DEMO_FRAMES.to_vec(),
        config: profile.train_config(seed),
        overwrite,
        oracle: {
            let mut oracle = profile.oracle_models();
            for m in DEMO_MODELS {
                if extra_oracles.iter().any(|o| o == m) && !oracle.iter().any(|o| o == m) {
                    oracle.push(m.to_string());
                }
            }
            oracle
        },
        seeds: Vec::new(),
        about: vec![
            (
                "command".to_string(),
                std::env::args().collect::<Vec<_>>().join(" "),
            ),
            ("profile".to_string(), profile.as_str().to_string()),
            ("seed".to_string(), seed.to_string()),
            (
                "synthetic benchmark".to_string(),
                format!(
                    "{scenarios} scenarios, {epochs} epochs ({})",
                    profile
                        .own_epochs()
                        .iter()
                        .map(|(m, e)| format!("{m} {e}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ),
        ],
    };
    run_experiment(&spec, log)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_profile_config_resolves_for_every_demo_model() {
        for profile in [Profile::Tiny, Profile::Quick, Profile::Full] {
            let config = profile.train_config(1);
            for m in DEMO_MODELS {
                let c = crate::pipeline::model_config(&config, m).expect("config");
                (models::find(m).expect("model").resolve)(&c).expect("resolves");
            }
            assert_eq!(config["epochs"], profile.size().epochs);
        }
    }
}
