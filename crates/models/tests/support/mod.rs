//! Hand-made samples shared by the model tests.

#![allow(dead_code)] // each test binary uses a part

use burn::module::{Module, ModuleVisitor, Param};
use burn::tensor::Tensor;
use prep::Sample;

/// A Cartesian sample with only a focal history and future.
pub fn sample(id: String, history: Vec<[f32; 2]>, future: Vec<[f32; 2]>) -> Sample {
    Sample::focal_only(id, history, future)
}

struct GradCheck<'a> {
    grads: &'a burn::tensor::Gradients,
    zero: Vec<String>,
    count: usize,
}

impl ModuleVisitor for GradCheck<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        self.count += 1;
        let g = param.val().grad(self.grads);
        let nonzero = g.is_some_and(|g| {
            g.into_data()
                .try_to_vec::<f32>()
                .unwrap_or_default()
                .iter()
                .any(|v| *v != 0.0)
        });
        if !nonzero {
            self.zero.push(format!("{:?}", param.val().dims()));
        }
    }
}

/// The parameters of `model` and the shapes of those whose gradient is missing
/// or all zero in `grads`.
pub fn params_without_gradient<M: Module>(
    model: &M,
    grads: &burn::tensor::Gradients,
) -> (usize, Vec<String>) {
    let mut check = GradCheck {
        grads,
        zero: Vec::new(),
        count: 0,
    };
    model.visit(&mut check);
    (check.count, check.zero)
}

/// Trains `model` on the items `indices` of `data` for 300 Adam steps (rate
/// `lr` for 200, then `lr / 3`) and returns it with its first and last loss.
pub fn overfit<N: models::Network>(
    mut model: N,
    data: &N::Data,
    indices: &[usize],
    lr: f64,
) -> (N, f64, f64) {
    use burn::optim::{AdamConfig, GradientsParams};
    let device = models::train::training_device();
    let mut optim = AdamConfig::new().init();
    let (mut first, mut last) = (f64::NAN, f64::NAN);
    for step in 0..300 {
        let at = models::TrainStep {
            epoch: step,
            epochs: 300,
            step: 0,
            seed: 1,
        };
        let loss = model.loss(data, indices, at, &device);
        let value = f64::from(loss.clone().into_data().try_to_vec::<f32>().expect("loss")[0]);
        if step == 0 {
            first = value;
        }
        last = value;
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optim.step(if step < 200 { lr } else { lr / 3.0 }, model, grads);
    }
    (model, first, last)
}

/// Trains network `N` twice with `config` in two temporary run folders, checks
/// that both give the same per-epoch metrics and that they are finite, and
/// returns them as `(train_loss, val_ade_m, val_fde_m)` per epoch.
pub fn trains_deterministically<N: models::Network>(
    config: &models::config::TrainConfig<N::Config>,
    train_set: &[Sample],
    val_set: &[Sample],
) -> Vec<(f64, f64, f64)> {
    let run = |dir: &std::path::Path| {
        models::train::train::<N>(dir, config, train_set, val_set, false)
            .expect("train")
            .into_iter()
            .map(|m| (m.train_loss, m.val_ade_m, m.val_fde_m))
            .collect::<Vec<_>>()
    };
    let (a, b) = (
        tempfile::tempdir().expect("tmp"),
        tempfile::tempdir().expect("tmp"),
    );
    let first = run(a.path());
    assert_eq!(first, run(b.path()), "the same config trained twice");
    assert!(
        first
            .iter()
            .all(|(l, a, f)| l.is_finite() && a.is_finite() && f.is_finite())
    );
    first
}

/// The parameter counts of the registered model `model`'s presets `names`.
pub fn preset_parameters<const N: usize>(model: &str, names: [&str; N]) -> [usize; N] {
    let presets = (models::find(model).expect("registered").presets)();
    names.map(|name| {
        presets
            .iter()
            .find(|p| p.name == name)
            .unwrap_or_else(|| panic!("{model} has no preset {name}"))
            .parameters
    })
}

/// Every mode's points of `model`'s 6-mode forecasts, flattened per sample.
pub fn forecast_points<N: models::Network>(model: &N, samples: &[&Sample]) -> Vec<Vec<[f32; 2]>> {
    model
        .forecast(samples, 6, &models::train::training_device())
        .expect("forecast")
        .into_iter()
        .map(|f| f.modes.into_iter().flat_map(|m| m.points_sample).collect())
        .collect()
}

/// Whether two point lists agree to 1e-4 m in both coordinates.
pub fn close(x: &[[f32; 2]], y: &[[f32; 2]]) -> bool {
    x.len() == y.len()
        && x.iter()
            .zip(y)
            .all(|(p, q)| (p[0] - q[0]).abs() < 1e-4 && (p[1] - q[1]).abs() < 1e-4)
}

/// Checks that a forecast's probabilities sum to 1 and come most probable first.
pub fn assert_sorted_probabilities(f: &models::Forecast) {
    let p = f.probabilities.as_ref().expect("probabilities");
    assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-9, "{p:?}");
    assert!(p.windows(2).all(|w| w[0] >= w[1]), "{p:?}");
}
