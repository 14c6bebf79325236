//! Stage 1: what an experiment runs. [`ExperimentSpec`] is what a caller asks
//! for; [`Plan`] is that request checked (every model known, every config
//! resolved once, per seed) and laid out as jobs. Raw JSON configs stop here:
//! later stages read a job's config from the plan.

use std::collections::HashMap;
use std::path::PathBuf;

use prep::Frame;

use crate::{ExperimentError, Log, Result};

/// What [`super::run_experiment`] trains and evaluates.
#[derive(Clone, Debug)]
pub struct ExperimentSpec {
    /// Shift benchmark folder.
    pub bench: PathBuf,
    /// Report folder: `table2.md`, `table2.csv`, `results.json`, `figures/`,
    /// `runs/`, `predictions/`.
    pub out: PathBuf,
    /// Registered model names, in table order.
    pub models: Vec<String>,
    /// Frames, in table order.
    pub frames: Vec<Frame>,
    /// Training config (JSON) for every model; absent fields default. A
    /// `"per_model": {"<model>": {...}}` section overrides fields for one model
    /// ([`model_config`]).
    pub config: serde_json::Value,
    /// Rebuild a pair whose folder was made by another config (else refuse).
    pub overwrite: bool,
    /// Models that also train an oracle (fold `a` of the unseen domains in its
    /// training set) in every frame, for the shift gap on fold `b`.
    pub oracle: Vec<String>,
    /// Training seeds: with two or more, every run is made once per seed (folders
    /// `<pair>-seed<s>`) and Table II shows the mean ± std; otherwise one run
    /// with the config's seed.
    pub seeds: Vec<u64>,
    /// "What was run" lines for `index.html` (command, seed, profile, …); the
    /// models, frames, machine and wall time are added.
    pub about: Vec<(String, String)>,
}

/// The training config of `model` in an experiment config: the shared fields,
/// then the fields of `per_model.<model>` over them (a nested `model` section is
/// merged field by field).
///
/// # Errors
/// `per_model` or one of its entries is not a JSON object.
pub fn model_config(config: &serde_json::Value, model: &str) -> Result<serde_json::Value> {
    let mut shared = config.clone();
    let per_model = shared.as_object_mut().and_then(|o| o.remove("per_model"));
    let Some(per_model) = per_model else {
        return Ok(shared);
    };
    let bad = |what: &str| {
        ExperimentError::Usage(format!(
            "training config: `per_model{what}` must be a JSON object"
        ))
    };
    let per_model = per_model.as_object().ok_or_else(|| bad(""))?;
    let Some(own) = per_model.get(model) else {
        return Ok(shared);
    };
    let own = own.as_object().ok_or_else(|| bad(&format!(".{model}")))?;
    let out = shared
        .as_object_mut()
        .ok_or_else(|| ExperimentError::Usage("training config must be a JSON object".into()))?;
    for (key, value) in own {
        match (out.get_mut(key), value) {
            (Some(serde_json::Value::Object(a)), serde_json::Value::Object(b)) => {
                for (k, v) in b {
                    a.insert(k.clone(), v.clone());
                }
            }
            _ => {
                out.insert(key.clone(), value.clone());
            }
        }
    }
    Ok(shared)
}

/// The name of a (model, frame) pair: its run and prediction folders.
pub fn pair_name(model: &str, frame: Frame) -> String {
    format!("{model}-{}", frame.as_str())
}

/// The run folder name of a (model, frame) pair with one of several seeds
/// (`<model>-<frame>-seed<s>`), or of its only run (`<model>-<frame>`).
pub fn run_name(model: &str, frame: Frame, seed: Option<u64>) -> String {
    match seed {
        Some(s) => format!("{}-seed{s}", pair_name(model, frame)),
        None => pair_name(model, frame),
    }
}

/// A (model, frame) pair: one row of Table II.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(crate) struct Pair<'a> {
    /// Registered model name.
    pub model: &'a str,
    /// The frame its samples are normalized into.
    pub frame: Frame,
}

/// One training run of a pair: with one of several seeds, or its only run
/// (`None`: the config's own seed).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(crate) struct RunKey<'a> {
    /// The pair.
    pub pair: Pair<'a>,
    /// Its seed, when the experiment runs several.
    pub seed: Option<u64>,
}

/// What a job trains on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum JobKind {
    /// The pair on the seen training set, evaluated on every split.
    Pair,
    /// Its oracle (fold `a` of the unseen domains added), scored on fold `b`.
    Oracle,
}

/// One unit of work of an experiment.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Job<'a> {
    /// Pair or oracle.
    pub kind: JobKind,
    /// The run it makes.
    pub run: RunKey<'a>,
}

impl Job<'_> {
    /// Its folder's name under `runs/`.
    pub fn name(&self) -> String {
        let RunKey { pair, seed } = self.run;
        let name = run_name(pair.model, pair.frame, seed);
        match self.kind {
            JobKind::Pair => name,
            JobKind::Oracle => format!("{name}-oracle"),
        }
    }
}

/// A run's training config: as given (with the run's seed in place of the
/// config's own), and resolved by its model (every default filled in).
#[derive(Clone, Debug)]
pub(crate) struct RunConfig {
    /// The config handed to training.
    pub given: serde_json::Value,
    /// The model's resolved form: what the run's stamp records.
    pub resolved: serde_json::Value,
}

/// A checked [`ExperimentSpec`]: its pairs in table order, its seeds, each
/// (model, seed)'s resolved config, and its jobs.
pub(crate) struct Plan<'a> {
    /// What was asked for.
    pub spec: &'a ExperimentSpec,
    /// Every (model, frame) pair, in table order (models, then frames).
    pub pairs: Vec<Pair<'a>>,
    /// The seeds each pair runs with ([`ExperimentSpec::seeds`] when two or
    /// more, otherwise one run with the config's seed).
    pub seeds: Vec<Option<u64>>,
    /// Every job ([`Plan::schedule`]): the pairs of each seed, then (with
    /// folds) the oracles of each seed.
    pub jobs: Vec<Job<'a>>,
    /// The seed of the bootstrap intervals: the config's training seed (1
    /// when it has none).
    pub interval_seed: u64,
    /// Whether the benchmark has folds of the unseen domains (the shift gap).
    pub folds: bool,
    configs: HashMap<(String, Option<u64>), RunConfig>,
}

impl<'a> Plan<'a> {
    /// Checks `spec`: every model registered, every (model, seed)'s config
    /// resolving, at least one model and one frame. The plan has no jobs until
    /// [`Plan::schedule`].
    ///
    /// # Errors
    /// An unknown model, a config its model rejects, no model or no frame.
    pub fn new(spec: &'a ExperimentSpec) -> Result<Plan<'a>> {
        let seeds: Vec<Option<u64>> = if spec.seeds.len() > 1 {
            spec.seeds.iter().copied().map(Some).collect()
        } else {
            vec![None]
        };
        let mut configs = HashMap::new();
        for model in &spec.models {
            let entry = models::find(model)?;
            // The config as given is checked too: a bad value that every
            // seed happens to replace (`"seed": -1` with `--seeds 1,2`) is
            // still the caller's mistake.
            (entry.resolve)(&model_config(&spec.config, model)?)?;
            for &seed in &seeds {
                let mut given = model_config(&spec.config, model)?;
                if let (Some(s), Some(o)) = (seed, given.as_object_mut()) {
                    o.insert("seed".into(), s.into());
                }
                let resolved = (entry.resolve)(&given)?;
                configs.insert((model.clone(), seed), RunConfig { given, resolved });
            }
        }
        if spec.models.is_empty() || spec.frames.is_empty() {
            return Err(ExperimentError::Usage(
                "at least one model and one frame are needed".into(),
            ));
        }
        let pairs: Vec<Pair<'a>> = spec
            .models
            .iter()
            .flat_map(|m| {
                spec.frames.iter().map(move |&frame| Pair {
                    model: m.as_str(),
                    frame,
                })
            })
            .collect();
        let interval_seed = spec
            .config
            .get("seed")
            .and_then(serde_json::Value::as_u64)
            .unwrap_or(models::DEFAULT_SEED);
        Ok(Plan {
            spec,
            pairs,
            seeds,
            jobs: Vec::new(),
            interval_seed,
            folds: false,
            configs,
        })
    }

    /// Lays out the jobs on a benchmark with or without `folds` of the unseen
    /// domains: the pairs of each seed, then (with folds) the oracles of each
    /// seed. Says when oracles were asked for but cannot run.
    #[must_use]
    pub fn schedule(mut self, folds: bool, log: Log<'_>) -> Plan<'a> {
        let spec = self.spec;
        let oracles: Vec<Pair<'a>> = self
            .pairs
            .iter()
            .copied()
            .filter(|p| spec.oracle.iter().any(|o| o == p.model))
            .collect();
        if !oracles.is_empty() && !folds {
            log(&format!(
                "no oracle runs: {} has no folds of the unseen domains (made before folds existed); rebuild the split for the shift gap",
                spec.bench.display()
            ));
        }
        let job = |kind, pair, seed| Job {
            kind,
            run: RunKey { pair, seed },
        };
        let mut jobs = Vec::new();
        for &seed in &self.seeds {
            jobs.extend(self.pairs.iter().map(|&p| job(JobKind::Pair, p, seed)));
        }
        if folds {
            for &seed in &self.seeds {
                jobs.extend(oracles.iter().map(|&p| job(JobKind::Oracle, p, seed)));
            }
        }
        self.jobs = jobs;
        self.folds = folds;
        self
    }

    /// The training config of a run.
    pub fn config(&self, run: RunKey<'_>) -> &RunConfig {
        // Every (model, seed) of the plan was resolved in `new`.
        &self.configs[&(run.pair.model.to_string(), run.seed)]
    }

    /// The number of pair runs (pairs × seeds).
    pub fn pair_runs(&self) -> usize {
        self.pairs.len() * self.seeds.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn per_model_fields_override_the_shared_ones() {
        let config = serde_json::json!({
            "epochs": 10,
            "seed": 3,
            "model": {"hidden": 16},
            "per_model": {"hivt": {"epochs": 4, "model": {"heads": 2}}},
        });
        let hivt = model_config(&config, "hivt").expect("hivt");
        assert_eq!(
            hivt,
            serde_json::json!({"epochs": 4, "seed": 3, "model": {"hidden": 16, "heads": 2}})
        );
        let nn = model_config(&config, "nn").expect("nn");
        assert_eq!(
            nn,
            serde_json::json!({"epochs": 10, "seed": 3, "model": {"hidden": 16}})
        );
        let bad = serde_json::json!({"per_model": {"hivt": 4}});
        let err = model_config(&bad, "hivt").expect_err("not an object");
        assert!(err.to_string().contains("per_model.hivt"), "{err}");
    }

    #[test]
    fn a_plan_resolves_each_seed_and_orders_pairs_before_oracles() {
        let spec = ExperimentSpec {
            bench: PathBuf::from("bench"),
            out: PathBuf::from("out"),
            models: vec!["nn".into(), "lstm-ed".into()],
            frames: vec![Frame::Cartesian, Frame::Frenet],
            config: serde_json::json!({"epochs": 1, "seed": 7}),
            overwrite: false,
            oracle: vec!["nn".into()],
            seeds: vec![4, 5],
            about: Vec::new(),
        };
        let plan = Plan::new(&spec).expect("plan").schedule(true, &|_| {});
        assert_eq!(plan.pair_runs(), 8);
        assert_eq!(plan.jobs.len(), 8 + 4, "2 nn oracles × 2 seeds");
        assert!(plan.jobs[..8].iter().all(|j| j.kind == JobKind::Pair));
        assert_eq!(plan.jobs[8].name(), "nn-cartesian-seed4-oracle");
        assert_eq!(plan.interval_seed, 7);
        let run = plan.jobs[3].run;
        assert_eq!(plan.config(run).given["seed"], 4);
        assert_eq!(plan.config(run).resolved["seed"], 4);
        let said = std::sync::Mutex::new(Vec::new());
        let log = |l: &str| said.lock().expect("lock").push(l.to_string());
        let without_folds = Plan::new(&spec).expect("plan").schedule(false, &log);
        assert_eq!(without_folds.jobs.len(), 8);
        let said = said.lock().expect("lock");
        assert!(said[0].contains("no oracle runs"), "{said:?}");
        let bad_seed = ExperimentSpec {
            config: serde_json::json!({"epochs": 1, "seed": -1}),
            ..spec.clone()
        };
        assert!(
            Plan::new(&bad_seed).is_err(),
            "the config as given is checked"
        );
        let unknown = ExperimentSpec {
            models: vec!["nope".into()],
            ..spec.clone()
        };
        assert!(Plan::new(&unknown).is_err());
        let empty = ExperimentSpec {
            frames: Vec::new(),
            ..spec
        };
        assert!(Plan::new(&empty).is_err());
    }
}
