//! Hand-made samples shared by the model tests.

#![allow(dead_code)] // each test binary uses a part

use burn::module::{Module, ModuleVisitor, Param};
use burn::tensor::Tensor;
use prep::{Frame, Sample, SampleTransform};

/// A Cartesian sample with only a focal history and future.
pub fn sample(id: String, history: Vec<[f32; 2]>, future: Vec<[f32; 2]>) -> Sample {
    Sample {
        scenario_id: id,
        city: "toy".into(),
        frame: Frame::Cartesian,
        obs_steps: history.len(),
        pred_steps: future.len(),
        focal_history: history,
        focal_heading: None,
        focal_future: Some(future),
        neighbour_ids: Vec::new(),
        neighbour_history: Vec::new(),
        neighbour_history_mask: Vec::new(),
        neighbour_future: Vec::new(),
        neighbour_future_mask: Vec::new(),
        lane_vectors: Vec::new(),
        lane_of_vector: Vec::new(),
        lane_attributes: Vec::new(),
        transform: SampleTransform::Cartesian {
            origin: [0.0, 0.0],
            heading_rad: 0.0,
        },
    }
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
