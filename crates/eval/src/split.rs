//! Predictions of a whole split (the documented `predictions.json` format) and
//! their metrics per K and domain (the `metrics.json` document). Shared by the
//! CLI's `experiment`, `predict` and `evaluate` and by the Python bindings.
//!
//! A predictions document given to `evaluate` is read by [`parse_predictions`],
//! strictly:
//!
//! * one JSON object `{"run"?, "split"?, "k"?, "scenarios": [{"id", "modes",
//!   "probabilities"?, "domain"?, "ground_truth"?}]}` (`k` defaults to 6);
//!   an unknown key at any level (a misspelt `probabilities`, `K` for `k`) is
//!   an error naming its path, and so is anything but whitespace after the
//!   object;
//! * `probabilities` is null or one number per mode, each finite and
//!   non-negative, not all 0. When they sum to 1 within
//!   [`PROBABILITY_SUM_TOLERANCE`] (1e-6) they are used as given; otherwise
//!   (scores, percentages, 1e308s) they are divided by their sum, without
//!   overflow, and the scenario is reported ([`Normalised`]) so the caller can
//!   warn. The metrics then renormalise the K most probable modes over
//!   themselves, as argoverse-api does.

use std::collections::BTreeMap;

use frenet::Point2;
use serde::{Deserialize, Serialize};

use crate::{EvalError, Forecast, Grouped, Summary, evaluate};

/// One scenario's prediction, city frame. Unknown fields are rejected.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioPrediction {
    /// Scenario id.
    pub id: String,
    /// Its domain (from the benchmark's manifest).
    #[serde(default)]
    pub domain: usize,
    /// `[K][pred][2]`, city frame, metres.
    pub modes: Vec<Vec<[f64; 2]>>,
    /// One per mode, or null (deterministic models: the mode order is the
    /// ranking). Finite and non-negative, summing to 1 (within 1e-6; else
    /// [`parse_predictions`] normalises them and reports it).
    #[serde(default)]
    pub probabilities: Option<Vec<f64>>,
    /// `[pred][2]`, city frame, read from the scenario file (never through a
    /// frame). Optional in a file given to `evaluate`, which reads it itself.
    #[serde(default)]
    pub ground_truth: Vec<[f64; 2]>,
}

/// The predictions of one run on one split. Unknown fields are rejected.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SplitPrediction {
    /// The run directory (or any name of the model).
    #[serde(default)]
    pub run: String,
    /// The split's name.
    #[serde(default)]
    pub split: String,
    /// Modes asked for.
    #[serde(default = "default_k")]
    pub k: usize,
    /// One per scenario with a ground-truth future, in manifest order.
    pub scenarios: Vec<ScenarioPrediction>,
}

fn default_k() -> usize {
    6
}

/// How far from 1 the probabilities of a scenario may sum before
/// [`parse_predictions`] normalises them.
pub const PROBABILITY_SUM_TOLERANCE: f64 = 1e-6;

/// A scenario whose probabilities did not sum to 1 (within
/// [`PROBABILITY_SUM_TOLERANCE`]) and were divided by their sum.
#[derive(Clone, Debug, PartialEq)]
pub struct Normalised {
    /// The scenario id.
    pub scenario: String,
    /// Their sum as given (infinite when it is beyond the range of f64).
    pub sum: f64,
}

/// Scenarios named in full by [`normalised_summary`].
const NORMALISED_LISTED: usize = 20;

/// What to tell the user when probabilities were normalised: `what` (the file),
/// how many scenarios, and the first 20 of them with their sums, one a line.
pub fn normalised_summary(what: &str, normalised: &[Normalised]) -> String {
    let mut lines = vec![format!(
        "{what}: the probabilities of {} scenario(s) do not sum to 1 (within 1e-6) and were normalised:",
        normalised.len()
    )];
    lines.extend(
        normalised
            .iter()
            .take(NORMALISED_LISTED)
            .map(|n| format!("  {n}")),
    );
    if normalised.len() > NORMALISED_LISTED {
        lines.push(format!(
            "  … and {} more",
            normalised.len() - NORMALISED_LISTED
        ));
    }
    lines.join("\n")
}

impl std::fmt::Display for Normalised {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.sum.is_finite() {
            write!(
                f,
                "scenario {}: probabilities sum to {}",
                self.scenario, self.sum
            )
        } else {
            write!(
                f,
                "scenario {}: probabilities sum beyond the range of f64",
                self.scenario
            )
        }
    }
}

/// A predictions document read by [`parse_predictions`].
#[derive(Clone, Debug, PartialEq)]
pub struct ParsedPredictions {
    /// The predictions, probabilities normalised.
    pub predictions: SplitPrediction,
    /// The scenarios whose probabilities were normalised, in file order.
    pub normalised: Vec<Normalised>,
}

/// Why a predictions document cannot be read.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PredictionsError {
    /// Not JSON, or not of the format: a missing, unknown (misspelt) or
    /// repeated key, a value of the wrong type, a number out of range.
    #[error("not a predictions file: at {path}: {message}")]
    Format {
        /// Where in the document (`.` the top level, `scenarios[3].modes`).
        path: String,
        /// What is wrong there.
        message: String,
    },
    /// Something other than whitespace after the JSON document.
    #[error("not a predictions file: data after the JSON document: {0}")]
    Trailing(String),
    /// A scenario whose probabilities cannot be used.
    #[error(transparent)]
    Probabilities(#[from] SplitEvalError),
}

/// Reads a predictions document (the text of a `predictions.json`) strictly,
/// as the [module docs](self) describe: unknown keys at any level and trailing
/// data are errors naming where; probabilities must be one per mode, finite
/// and non-negative, and are normalised when they do not sum to 1 within
/// [`PROBABILITY_SUM_TOLERANCE`] (each such scenario listed in
/// [`ParsedPredictions::normalised`]). A leading byte-order mark is skipped.
///
/// # Errors
/// [`PredictionsError`]: naming the key path, or the scenario.
pub fn parse_predictions(text: &str) -> Result<ParsedPredictions, PredictionsError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut de = serde_json::Deserializer::from_str(text);
    let mut predictions: SplitPrediction =
        serde_path_to_error::deserialize(&mut de).map_err(|e| PredictionsError::Format {
            path: e.path().to_string(),
            message: e.inner().to_string(),
        })?;
    de.end()
        .map_err(|e| PredictionsError::Trailing(e.to_string()))?;
    let normalised = normalise_probabilities(&mut predictions)?;
    Ok(ParsedPredictions {
        predictions,
        normalised,
    })
}

/// Checks every scenario's probabilities (one per mode, finite and
/// non-negative, not all 0) and divides those that do not sum to 1 within
/// [`PROBABILITY_SUM_TOLERANCE`] by their sum (scaled by their largest value
/// first, so that no sum overflows). Returns the scenarios normalised.
///
/// # Errors
/// The first scenario whose probabilities cannot be used, named.
pub fn normalise_probabilities(
    predictions: &mut SplitPrediction,
) -> Result<Vec<Normalised>, SplitEvalError> {
    let mut normalised = Vec::new();
    for p in &mut predictions.scenarios {
        let modes = p.modes.len();
        let Some(probabilities) = p.probabilities.as_mut() else {
            continue;
        };
        let fail = |reason: String| SplitEvalError {
            scenario: p.id.clone(),
            reason: EvalError::Probabilities(reason),
        };
        if probabilities.len() != modes {
            return Err(fail(format!(
                "{} for {modes} trajectories",
                probabilities.len()
            )));
        }
        if let Some((i, v)) = probabilities
            .iter()
            .enumerate()
            .find(|(_, v)| !(v.is_finite() && **v >= 0.0))
        {
            return Err(fail(format!(
                "probability {i} is {v}: each must be finite and non-negative"
            )));
        }
        let sum: f64 = probabilities.iter().sum();
        if (sum - 1.0).abs() <= PROBABILITY_SUM_TOLERANCE {
            continue;
        }
        let top = probabilities.iter().copied().fold(0.0, f64::max);
        if top <= 0.0 {
            if modes == 0 {
                continue;
            }
            return Err(fail("all 0: they cannot be normalised".into()));
        }
        let scaled: f64 = probabilities.iter().map(|v| v / top).sum();
        for v in probabilities.iter_mut() {
            *v = *v / top / scaled;
        }
        normalised.push(Normalised {
            scenario: p.id.clone(),
            sum,
        });
    }
    Ok(normalised)
}

/// Metrics of one split.
#[derive(Clone, Debug, Default)]
pub struct SplitMetrics {
    /// Metrics per K (1 and the split's K), grouped by domain.
    pub by_k: BTreeMap<usize, Grouped<usize>>,
    /// Number of modes produced → number of scenarios.
    pub modes_produced: BTreeMap<usize, usize>,
}

impl SplitMetrics {
    /// The summary over every domain at `k`.
    pub fn all(&self, k: usize) -> Option<Summary> {
        self.by_k.get(&k).map(|g| g.combined(|_| true))
    }

    /// The `metrics.json` document: `modes_produced`, then per K (`k1`, `k6`)
    /// the summary over all domains and per domain.
    pub fn document(&self) -> serde_json::Value {
        let mut doc = serde_json::Map::new();
        doc.insert(
            "modes_produced".into(),
            serde_json::json!(self.modes_produced),
        );
        for (k, g) in &self.by_k {
            doc.insert(
                format!("k{k}"),
                serde_json::json!({"all": g.combined(|_| true), "per_domain": g.summaries()}),
            );
        }
        serde_json::Value::Object(doc)
    }
}

fn points(v: &[[f64; 2]]) -> Vec<Point2> {
    v.iter().map(|p| Point2::new(p[0], p[1])).collect()
}

/// Scores predictions at K = 1 and K = `predictions.k` (once when that is 1),
/// per domain (argoverse-api rules, [`evaluate`]).
///
/// # Errors
/// A prediction the metrics reject (no mode, a trajectory not exactly as long
/// as the ground truth, a coordinate not finite or beyond ±1e9 m), naming the
/// scenario.
pub fn evaluate_split(predictions: &SplitPrediction) -> Result<SplitMetrics, SplitEvalError> {
    let mut out = SplitMetrics::default();
    for p in &predictions.scenarios {
        *out.modes_produced.entry(p.modes.len()).or_insert(0) += 1;
        exactly_as_long(p)?;
        let gt = points(&p.ground_truth);
        let modes: Vec<Vec<Point2>> = p.modes.iter().map(|m| points(m)).collect();
        let ks: &[usize] = if predictions.k == 1 {
            &[1]
        } else {
            &[1, predictions.k]
        };
        for &k in ks {
            let m = evaluate(
                &Forecast {
                    modes: &modes,
                    probabilities: p.probabilities.as_deref(),
                },
                &gt,
                k,
            )
            .map_err(|reason| SplitEvalError {
                scenario: p.id.clone(),
                reason,
            })?;
            out.by_k.entry(k).or_default().add(p.domain, &m);
        }
    }
    Ok(out)
}

/// A split's file holds exactly the future's points per trajectory: a longer
/// one is another horizon or rate, not something to cut silently (the
/// metrics refuse a shorter one).
fn exactly_as_long(p: &ScenarioPrediction) -> Result<(), SplitEvalError> {
    let want = p.ground_truth.len();
    match p
        .modes
        .iter()
        .enumerate()
        .find(|(_, m)| m.len() > want && want > 0)
    {
        Some((mode, m)) => Err(SplitEvalError {
            scenario: p.id.clone(),
            reason: EvalError::Length {
                mode,
                got: m.len(),
                want,
            },
        }),
        None => Ok(()),
    }
}

/// Each scenario's metrics at `k`, by id.
///
/// # Errors
/// As [`evaluate_split`].
pub fn scenario_metrics(
    predictions: &SplitPrediction,
    k: usize,
) -> Result<BTreeMap<String, crate::ForecastMetrics>, SplitEvalError> {
    predictions
        .scenarios
        .iter()
        .map(|p| {
            exactly_as_long(p)?;
            let gt = points(&p.ground_truth);
            let modes: Vec<Vec<Point2>> = p.modes.iter().map(|m| points(m)).collect();
            evaluate(
                &Forecast {
                    modes: &modes,
                    probabilities: p.probabilities.as_deref(),
                },
                &gt,
                k,
            )
            .map(|m| (p.id.clone(), m))
            .map_err(|reason| SplitEvalError {
                scenario: p.id.clone(),
                reason,
            })
        })
        .collect()
}

/// A scenario whose prediction cannot be scored.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("scenario {scenario}: {reason}")]
pub struct SplitEvalError {
    /// The scenario id.
    pub scenario: String,
    /// Why (in the message, not a separate error source, so that a printed
    /// chain says it once).
    pub reason: EvalError,
}
