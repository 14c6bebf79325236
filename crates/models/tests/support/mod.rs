//! Hand-made samples shared by the model tests.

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
