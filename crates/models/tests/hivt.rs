//! HiVT: parameter count of HiVT-64, its scene graph, rotation and padding
//! invariance, gradients reaching every weight, overfitting one batch, and
//! deterministic training with dropout.

use models::config::TrainConfig;
use models::hivt::{Hivt, HivtConfig, SceneBatch};
use models::network::{DataShape, Network};
use models::train::{seeded_init, training_device};
use prep::{LaneAttributes, Sample};

mod support;
use support::{forecast_points, sample};

const OBS: usize = 6;
const PRED: usize = 4;

/// A focal agent driving along +x at `speed`, a leader and a follower on its lane,
/// an oncoming car at y = 3.5 m and a lane under each of them.
fn scene(id: usize, speed: f32, turn: f32) -> Sample {
    let path = |x0: f32, y: f32, v: f32, steps: std::ops::Range<usize>| -> Vec<[f32; 2]> {
        steps
            .map(|t| {
                let x = x0 + v * t as f32;
                [x, y + turn * x * x * 0.01]
            })
            .collect()
    };
    let mut s = sample(
        format!("s{id}"),
        path(0.0, 0.0, speed, 0..OBS),
        path(0.0, 0.0, speed, OBS..OBS + PRED),
    );
    for (k, (x0, y, v)) in [
        (12.0, 0.0, speed),
        (-10.0, 0.0, speed * 1.1),
        (40.0, 3.5, -8.0),
    ]
    .into_iter()
    .enumerate()
    {
        s.neighbour_ids.push(format!("n{k}"));
        s.neighbour_history.push(path(x0, y, v, 0..OBS));
        let mut mask = vec![true; OBS];
        if k == 1 {
            mask[0] = false; // appears at step 1
        }
        s.neighbour_history_mask.push(mask);
        s.neighbour_future.push(path(x0, y, v, OBS..OBS + PRED));
        s.neighbour_future_mask.push(vec![true; PRED]);
    }
    for (lane, y) in [0.0f32, 3.5].into_iter().enumerate() {
        for v in 0..10 {
            let x = -20.0 + 8.0 * v as f32;
            s.lane_vectors.push([x, y, x + 8.0, y]);
            s.lane_of_vector.push(lane as u32);
        }
        s.lane_attributes.push(LaneAttributes {
            lane_id: lane as i64,
            is_intersection: lane == 1,
            turn: if lane == 1 { 1 } else { 0 },
            has_traffic_control: false,
            ..LaneAttributes::default()
        });
    }
    s
}

fn rotated(s: &Sample, angle: f32, shift: [f32; 2]) -> Sample {
    let (c, si) = if angle == std::f32::consts::FRAC_PI_2 {
        (0.0, 1.0)
    } else {
        (angle.cos(), angle.sin())
    };
    let r = |p: [f32; 2]| {
        [
            c * p[0] - si * p[1] + shift[0],
            si * p[0] + c * p[1] + shift[1],
        ]
    };
    let mut out = s.clone();
    out.focal_history = s.focal_history.iter().map(|&p| r(p)).collect();
    out.focal_future = s
        .focal_future
        .as_ref()
        .map(|f| f.iter().map(|&p| r(p)).collect());
    out.neighbour_history = s
        .neighbour_history
        .iter()
        .map(|h| h.iter().map(|&p| r(p)).collect())
        .collect();
    out.neighbour_future = s
        .neighbour_future
        .iter()
        .map(|h| h.iter().map(|&p| r(p)).collect())
        .collect();
    out.lane_vectors = s
        .lane_vectors
        .iter()
        .map(|v| {
            let (a, b) = (r([v[0], v[1]]), r([v[2], v[3]]));
            [a[0], a[1], b[0], b[1]]
        })
        .collect();
    out
}

fn small() -> HivtConfig {
    HivtConfig {
        hidden: 16,
        heads: 2,
        temporal_layers: 1,
        global_layers: 1,
        ..HivtConfig::default()
    }
}

const SHAPE: DataShape = DataShape {
    obs_steps: OBS,
    pred_steps: PRED,
};

#[test]
fn hivt64_has_the_reference_parameter_count() {
    let [p, cpu] = support::preset_parameters("hivt", ["hivt-64", "cpu"]);
    // The reference HiVT-64 has 653,369 parameters (Argoverse 1: 20 + 30 steps).
    let reference = 653_369.0;
    let rel = (p as f64 - reference).abs() / reference;
    assert!(rel < 0.02, "hivt-64 has {p} parameters");
    assert!(cpu < p / 3, "{cpu}");
}

#[test]
fn the_scene_graph_follows_hivt() {
    let s = scene(0, 5.0, 0.0);
    let config = HivtConfig {
        local_radius_m: 30.0,
        lane_radius_m: 30.0,
        ..HivtConfig::default()
    };
    let b = SceneBatch::build(&[&s], &config, OBS, PRED);
    assert_eq!(b.nodes, 4);
    // The focal agent moves along its heading: displacement (5, 0) in its frame.
    let d = &b.displacement[2..4];
    assert!((d[0] - 5.0).abs() < 1e-5 && d[1].abs() < 1e-5, "{d:?}");
    assert_eq!(&b.displacement[0..2], &[0.0, 0.0], "first step has none");
    // The oncoming car has heading π: its own displacement is (8, 0) too.
    let oncoming = 3 * OBS + 2;
    let d = &b.displacement[2 * oncoming..2 * oncoming + 2];
    assert!((d[0] - 8.0).abs() < 1e-4 && d[1].abs() < 1e-4, "{d:?}");
    // Neighbour 1 appears at step 1: padding at 0, BOS at 1.
    assert!(b.padding[2 * OBS] && b.bos[2 * OBS + 1] && !b.bos[2 * OBS + 2]);
    // Agent–agent edges only within the radius and where both are observed.
    for (e, &dst) in b.aa_dst.iter().enumerate() {
        let rel = &b.aa_relative[2 * e..2 * e + 2];
        assert!(rel[0].hypot(rel[1]) <= 30.0 + 1e-4);
        assert!(!b.padding[dst as usize]);
    }
    // At step 0, the oncoming car (40 m ahead) is out of the focal agent's radius.
    let focal_step0: Vec<usize> = (0..b.aa_dst.len()).filter(|&e| b.aa_dst[e] == 0).collect();
    assert_eq!(focal_step0.len(), 1, "only the leader at step 0");
    // Global edges: every ordered pair observed at the last step, with cos/sin Δθ.
    assert_eq!(b.gl_dst.len(), 4 * 3);
    let e = (0..b.gl_dst.len())
        .find(|&e| b.gl_dst[e] == 0 && b.gl_src[e] == 3)
        .expect("oncoming → focal");
    let h = &b.gl_heading[2 * e..2 * e + 2];
    assert!((h[0] + 1.0).abs() < 1e-4 && h[1].abs() < 1e-3, "{h:?}");
    // Lane edges: starts within the radius of observed agents, with categoricals.
    assert!(!b.al_dst.is_empty());
    for (e, &t) in b.al_turn.iter().enumerate() {
        let rel = &b.al_relative[2 * e..2 * e + 2];
        assert!(rel[0].hypot(rel[1]) < 30.0);
        assert!(t <= 2);
    }
    // Velocity priors in each agent's frame: 5 and 8 m per step straight ahead
    // (the oncoming car's too), the median of the last displacements.
    let v = &b.velocity;
    assert!((v[0] - 5.0).abs() < 1e-4 && v[1].abs() < 1e-4, "{v:?}");
    assert!((v[6] - 8.0).abs() < 1e-4 && v[7].abs() < 1e-3, "{v:?}");
    // A single outlier among the last five steps does not move the median.
    let mut jolted = s.clone();
    jolted.focal_history[OBS - 3][1] += 4.0;
    let j = SceneBatch::build(&[&jolted], &config, OBS, PRED);
    let heading = (j.heading[0].1).atan2(j.heading[0].0);
    assert!(
        heading.abs() < 1e-6,
        "the last two steps still set the heading"
    );
    assert!(
        (j.velocity[0] - 5.0).abs() < 1e-4 && j.velocity[1].abs() < 1e-4,
        "{:?}",
        &j.velocity[..2]
    );
    // Targets in the agent frame: the focal agent goes straight on.
    let t0 = &b.target[0..2];
    assert!((t0[0] - 5.0).abs() < 1e-4 && t0[1].abs() < 1e-4, "{t0:?}");
    assert!(b.target_mask[..PRED].iter().all(|&m| m));
    // The CPU default trains on the focal agent only; the reference on every
    // agent observed at the last step (neighbour 1 too, which appears late).
    assert!(config.train_focal_only);
    assert!(b.target_mask[PRED..].iter().all(|&m| !m));
    let every = SceneBatch::build(
        &[&s],
        &HivtConfig {
            train_focal_only: false,
            ..config.clone()
        },
        OBS,
        PRED,
    );
    assert_eq!(every.predicted_nodes().0, vec![0, 1, 2, 3]);
}

#[test]
fn predictions_rotate_with_the_scene_and_ignore_batch_mates() {
    let device = training_device();
    let model = seeded_init::<Hivt>(&small(), SHAPE, 3, &device);
    let s = scene(1, 4.3, 1.0);
    let a = forecast_points(&model, &[&s]);
    // A quarter turn plus a whole-metre shift moves every f32 position exactly,
    // so any difference is the model's: to 1e-4 m. Any other angle and shift
    // round the scene's f32 positions by up to ~4e-6 m first, which the
    // untrained network amplifies to ~1e-3 m at 40 m: to 3e-3 m.
    for (angle, shift, tol) in [
        (std::f32::consts::FRAC_PI_2, [2.0f32, -3.0], 1e-4f32),
        (1.1, [30.0, -12.0], 3e-3),
    ] {
        let r = rotated(&s, angle, shift);
        let b = forecast_points(&model, &[&r]);
        let (c, si) = if angle == std::f32::consts::FRAC_PI_2 {
            (0.0, 1.0)
        } else {
            (angle.cos(), angle.sin())
        };
        for (p, q) in a[0].iter().zip(&b[0]) {
            let expect = [
                c * p[0] - si * p[1] + shift[0],
                si * p[0] + c * p[1] + shift[1],
            ];
            assert!(
                (expect[0] - q[0]).abs() < tol && (expect[1] - q[1]).abs() < tol,
                "angle {angle}: {expect:?} vs {q:?}"
            );
        }
    }
    // A neighbour never observed and a lane vector beyond every radius change nothing.
    let mut padded = s.clone();
    padded.neighbour_ids.push("ghost".into());
    padded.neighbour_history.push(vec![[3.0, 3.0]; OBS]);
    padded.neighbour_history_mask.push(vec![false; OBS]);
    padded.neighbour_future.push(vec![[3.0, 3.0]; PRED]);
    padded.neighbour_future_mask.push(vec![true; PRED]);
    padded.lane_vectors.push([900.0, 900.0, 901.0, 900.0]);
    padded.lane_of_vector.push(0);
    assert_eq!(forecast_points(&model, &[&padded]), a);
    // The same sample in a batch with a bigger one predicts the same.
    let mut big = scene(2, 7.0, -1.0);
    for k in 0..5 {
        big.neighbour_ids.push(format!("x{k}"));
        big.neighbour_history
            .push((0..OBS).map(|t| [t as f32, 7.0 + k as f32]).collect());
        big.neighbour_history_mask.push(vec![true; OBS]);
        big.neighbour_future.push(vec![[0.0, 0.0]; PRED]);
        big.neighbour_future_mask.push(vec![false; PRED]);
    }
    let together = forecast_points(&model, &[&big, &s]);
    for (p, q) in a[0].iter().zip(&together[1]) {
        assert!((p[0] - q[0]).abs() < 1e-4 && (p[1] - q[1]).abs() < 1e-4);
    }
}

#[test]
fn every_parameter_gets_a_gradient() {
    let device = training_device();
    let model = seeded_init::<Hivt>(&small(), SHAPE, 1, &device);
    let data: Vec<Sample> = (0..4).map(|i| scene(i, 3.0 + i as f32, 0.5)).collect();
    let loss = model.loss(&data, &[0, 1, 2, 3], models::TrainStep::default(), &device);
    let (count, zero) = support::params_without_gradient(&model, &loss.backward());
    assert!(count > 50, "{count} parameters");
    assert!(zero.is_empty(), "no gradient for {zero:?}");
}

#[test]
fn overfits_one_batch() {
    let device = training_device();
    let model = seeded_init::<Hivt>(&small(), SHAPE, 2, &device);
    let data: Vec<Sample> = (0..8)
        .map(|i| scene(i, 1.0 + 0.2 * i as f32, if i % 2 == 0 { 1.0 } else { -1.0 }))
        .collect();
    let idx: Vec<usize> = (0..8).collect();
    let (model, first_loss, last_loss) = support::overfit(model, &data, &idx, 3e-3);
    assert!(
        last_loss < 0.1 * first_loss,
        "loss {first_loss} -> {last_loss}"
    );
    let after: Vec<f64> = model
        .validate(&data, &idx, &device)
        .iter()
        .map(|e| e.ade_m)
        .collect();
    let mean = after.iter().sum::<f64>() / 8.0;
    assert!(mean < 0.15, "minADE after overfitting {mean} m");
}

#[test]
fn training_with_dropout_is_deterministic() {
    let train_set: Vec<Sample> = (0..12)
        .map(|i| scene(i, 3.0 + 0.5 * i as f32, 0.3))
        .collect();
    let val_set: Vec<Sample> = (0..4).map(|i| scene(50 + i, 4.0, -0.3)).collect();
    let config = TrainConfig {
        model: HivtConfig {
            dropout: 0.1,
            ..small()
        },
        epochs: 2,
        batch_size: 4,
        ..TrainConfig::default()
    };
    support::trains_deterministically::<Hivt>(&config, &train_set, &val_set);
    // HiVT's own training defaults: AdamW, weight decay 1e-4, cosine.
    let defaults = TrainConfig::<HivtConfig>::default();
    assert_eq!(defaults.weight_decay, 1e-4);
    let half = defaults.learning_rate_at(defaults.epochs / 2);
    assert!(
        (half - 0.5 * defaults.learning_rate).abs() < 1e-12,
        "{half}"
    );
    assert_eq!(defaults.learning_rate_at(0), defaults.learning_rate);
}

/// `scene` along three reference paths: its own frame (the x axis), a line at
/// 30° through the origin and a parallel line 3 m to the left.
fn three_paths(s: &Sample) -> Sample {
    let line = |a: f64, y: f64| -> Vec<[f64; 2]> {
        let (c, si) = (a.to_radians().cos(), a.to_radians().sin());
        [-100.0, 200.0]
            .iter()
            .map(|&t| [t * c - y * si, t * si + y * c])
            .collect()
    };
    Sample {
        frame: prep::Frame::Frenet,
        transform: prep::SampleTransform::Frenet {
            paths: vec![line(0.0, 0.0), line(30.0, 0.0), line(0.0, 3.0)],
            path_lanes: vec![vec![1], vec![2], vec![3]],
            scores: vec![3.0, 2.0, 1.0],
            s_offsets: vec![100.0, 100.0, 100.0],
            fallback: false,
            projection: prep::Projection::Interpolated,
        },
        ..s.clone()
    }
}

#[test]
fn multi_path_forecasts_keep_the_best_paths_modes_and_add_one_per_other_path() {
    let device = training_device();
    let single = seeded_init::<Hivt>(&small(), SHAPE, 5, &device);
    let spread = seeded_init::<Hivt>(
        &HivtConfig {
            spread_over_paths: true,
            ..small()
        },
        SHAPE,
        5,
        &device,
    );
    let s = three_paths(&scene(0, 1.0, 0.2));
    let one = single
        .forecast(&[&s], 6, &device)
        .expect("forecast")
        .remove(0);
    let many = spread
        .forecast(&[&s], 6, &device)
        .expect("forecast")
        .remove(0);
    assert_eq!(many.modes.len(), 6);
    let on = |p: usize| many.modes.iter().filter(|m| m.path == p).count();
    assert_eq!((on(0), on(1), on(2)), (4, 1, 1));
    let p = many.probabilities.clone().expect("probabilities");
    assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-9, "{p:?}");
    assert!(p.windows(2).all(|w| w[0] >= w[1]), "{p:?}");
    // The selected path's modes are the single-path forecast's four most probable.
    let own: Vec<&Vec<[f32; 2]>> = many
        .modes
        .iter()
        .filter(|m| m.path == 0)
        .map(|m| &m.points_sample)
        .collect();
    for m in &one.modes[..4] {
        assert!(own.contains(&&m.points_sample));
    }
    // Another path's mode is the scene predicted in that path's frame.
    let other = spread
        .forecast(&[&s.reframed(1).expect("reframed")], 6, &device)
        .expect("forecast");
    let best_there = &single
        .forecast(&[&s.reframed(1).expect("reframed")], 1, &device)
        .expect("forecast")[0]
        .modes[0];
    let mode1 = many.modes.iter().find(|m| m.path == 1).expect("path 1");
    assert_eq!(mode1.points_sample, best_there.points_sample);
    assert_eq!(other[0].modes.len(), 6);
    // A sample with one frame is predicted as without the option.
    let cart = scene(1, 1.0, 0.2);
    assert_eq!(
        single.forecast(&[&cart], 6, &device).expect("forecast"),
        spread.forecast(&[&cart], 6, &device).expect("forecast")
    );
}

#[test]
fn the_velocity_prior_is_a_constant_velocity_rollout_added_to_the_locations() {
    let device = training_device();
    let model = seeded_init::<Hivt>(&small(), SHAPE, 4, &device);
    let s = scene(3, 4.0, 1.0);
    let b = model.scene(&[&s]);
    let mut faster = b.clone();
    faster.velocity[0] += 1.5; // the focal agent, 1.5 m per step more along its heading
    let drop = &mut models::tensor::Dropper::off();
    let host = |b: &SceneBatch, drop: &mut models::tensor::Dropper| -> Vec<f32> {
        let out = model.forward(b, Some(&[0]), &device, drop);
        out.loc.into_data().try_to_vec::<f32>().expect("f32")
    };
    let (a, f) = (host(&b, drop), host(&faster, drop));
    // [1, K, P, 2]: every mode's step t moves by (t + 1) · 1.5 m in x, not at all in y.
    for (i, (x, y)) in a.iter().zip(&f).enumerate() {
        let t = (i / 2) % PRED;
        let expect = if i % 2 == 0 {
            1.5 * (t + 1) as f32
        } else {
            0.0
        };
        assert!((y - x - expect).abs() < 1e-4, "entry {i}: {x} → {y}");
    }
    // Without the prior the velocity is not read at all.
    let plain = seeded_init::<Hivt>(
        &HivtConfig {
            predict_offsets: false,
            ..small()
        },
        SHAPE,
        4,
        &device,
    );
    let run = |b: &SceneBatch| {
        plain
            .forward(b, Some(&[0]), &device, &mut models::tensor::Dropper::off())
            .loc
            .into_data()
            .try_to_vec::<f32>()
            .expect("f32")
    };
    assert_eq!(run(&b), run(&faster));
}
