//! Predictions of a whole split (the documented `predictions.json` format) and
//! their metrics per K and domain (the `metrics.json` document). Shared by the
//! CLI's `experiment`, `predict` and `evaluate` and by the Python bindings.

use std::collections::BTreeMap;

use frenet::Point2;
use serde::{Deserialize, Serialize};

use crate::{EvalError, Forecast, Grouped, Summary, evaluate};

/// One scenario's prediction, city frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScenarioPrediction {
    /// Scenario id.
    pub id: String,
    /// Its domain (from the benchmark's manifest).
    #[serde(default)]
    pub domain: usize,
    /// `[K][pred][2]`, city frame, metres.
    pub modes: Vec<Vec<[f64; 2]>>,
    /// One per mode, or null (deterministic models: the mode order is the ranking).
    #[serde(default)]
    pub probabilities: Option<Vec<f64>>,
    /// `[pred][2]`, city frame, read from the scenario file (never through a
    /// frame). Optional in a file given to `evaluate`, which reads it itself.
    #[serde(default)]
    pub ground_truth: Vec<[f64; 2]>,
}

/// The predictions of one run on one split.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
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
