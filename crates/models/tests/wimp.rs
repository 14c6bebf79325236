//! WIMP: the README config's parameter count, the EWTA schedule, heuristic
//! centerlines and their attention windows on a hand-made lane graph, WIMP's
//! frame and its inverse, gradients reaching every weight, overfitting one
//! batch, padding invariance and deterministic training.

use models::config::TrainConfig;
use models::network::{DataShape, Network};
use models::train::{seeded_init, training_device};
use models::wimp::centerline::{closest, heuristic_centerline, lane_polylines, windows};
use models::wimp::{Wimp, WimpConfig, WimpScene};
use prep::{LaneAttributes, Sample};

mod support;
use support::{close, forecast_points, sample};

const OBS: usize = 8;
const PRED: usize = 6;

const SHAPE: DataShape = DataShape {
    obs_steps: OBS,
    pred_steps: PRED,
};

/// Lane 0 (x −40…0, y 0) leads into lane 1 (x 0…60, y 0, straight) and lane 2
/// (from (0, 0) bending left to (40, 30)); lane 3 (x 60…−40, y 3.5) runs the
/// other way. 2 m segments.
fn add_lanes(s: &mut Sample) {
    let mut push = |lane: u32, points: Vec<[f32; 2]>| {
        for w in points.windows(2) {
            s.lane_vectors.push([w[0][0], w[0][1], w[1][0], w[1][1]]);
            s.lane_of_vector.push(lane);
        }
    };
    let line = |x0: f32, x1: f32, y: f32| -> Vec<[f32; 2]> {
        let n = ((x1 - x0).abs() / 2.0) as usize;
        (0..=n)
            .map(|i| [x0 + (x1 - x0) * i as f32 / n as f32, y])
            .collect()
    };
    push(0, line(-40.0, 0.0, 0.0));
    push(1, line(0.0, 60.0, 0.0));
    push(
        2,
        (0..=25)
            .map(|i| {
                let a = i as f32 / 25.0 * std::f32::consts::FRAC_PI_2;
                [30.0 * a.sin(), 30.0 * (1.0 - a.cos())]
            })
            .collect(),
    );
    push(3, line(60.0, -40.0, 3.5));
    s.lane_attributes = vec![
        LaneAttributes {
            lane_id: 10,
            successors: vec![1, 2],
            ..LaneAttributes::default()
        },
        LaneAttributes {
            lane_id: 11,
            predecessors: vec![0],
            ..LaneAttributes::default()
        },
        LaneAttributes {
            lane_id: 12,
            predecessors: vec![0],
            turn: -1,
            ..LaneAttributes::default()
        },
        LaneAttributes {
            lane_id: 13,
            ..LaneAttributes::default()
        },
    ];
}

/// A focal agent along +x at `speed` ending at x = 0 (turning left by `turn`
/// in its future), a leader and an oncoming car.
fn scene(id: usize, speed: f32, turn: f32) -> Sample {
    let path = |x0: f32, y: f32, v: f32, steps: std::ops::Range<usize>, bend: f32| {
        steps
            .map(|t| {
                let x = x0 + v * (t as f32 - (OBS - 1) as f32);
                [x, y + bend * (x - x0).max(0.0).powi(2) * 0.03]
            })
            .collect::<Vec<_>>()
    };
    let mut s = sample(
        format!("s{id}"),
        path(0.0, 0.0, speed, 0..OBS, 0.0),
        path(0.0, 0.0, speed, OBS..OBS + PRED, turn),
    );
    for (k, (x0, y, v)) in [(12.0, 0.0, speed * 0.9), (40.0, 3.5, -6.0)]
        .into_iter()
        .enumerate()
    {
        s.neighbour_ids.push(format!("n{k}"));
        s.neighbour_history.push(path(x0, y, v, 0..OBS, 0.0));
        s.neighbour_history_mask.push(vec![true; OBS]);
        s.neighbour_future
            .push(path(x0, y, v, OBS..OBS + PRED, 0.0));
        s.neighbour_future_mask.push(vec![true; PRED]);
    }
    add_lanes(&mut s);
    s
}

fn small() -> WimpConfig {
    WimpConfig {
        hidden: 16,
        heads: 2,
        centerline_points: 40,
        ..WimpConfig::default()
    }
}

#[test]
fn the_readme_config_has_the_reference_parameter_count() {
    // Counted from wqi/WIMP's module definitions with the README's flags
    // (hidden 512, 4 layers, 6 mixtures, 4 heads): encoder 20,505,602, GAT
    // 1,054,728, decoder 36,255,774.
    let [cpu, paper] = support::preset_parameters("wimp", ["cpu", "wimp"]);
    assert_eq!(paper, 57_816_104);
    assert_eq!(cpu, 433_832);
}

#[test]
fn ewta_k_follows_its_definition() {
    let paper = WimpConfig::paper();
    // The reference: k_values[min(epoch // 10, 5)].
    let ks: Vec<usize> = (0..70).map(|e| paper.ewta_k(e, 120)).collect();
    for (e, &k) in ks.iter().enumerate() {
        assert_eq!(k, [6, 5, 4, 3, 2, 1][(e / 10).min(5)], "epoch {e}");
    }
    // Spread: 6 at the first epoch, 1 at the last, never increasing.
    let spread = WimpConfig::default();
    for epochs in [1usize, 2, 3, 6, 10, 37] {
        let ks: Vec<usize> = (0..epochs).map(|e| spread.ewta_k(e, epochs)).collect();
        assert_eq!(*ks.last().expect("k"), 1, "{epochs} epochs: {ks:?}");
        if epochs > 1 {
            assert_eq!(ks[0], 6);
        }
        assert!(ks.windows(2).all(|w| w[0] >= w[1]), "{ks:?}");
    }
    assert_eq!(
        (0..6).map(|e| spread.ewta_k(e, 6)).collect::<Vec<_>>(),
        vec![6, 5, 4, 3, 2, 1]
    );
}

#[test]
fn the_centerline_follows_the_observed_lane_and_the_windows_span_to_the_waypoint() {
    let s = scene(0, 3.0, 0.0);
    let lanes = lane_polylines(&s);
    assert_eq!(lanes.len(), 4);
    let config = WimpConfig::default().centerline();
    // The focal agent drove along lane 0 to x = 0: its centerline is y = 0
    // (lane 0, then the first successor), from 5 m behind its first point.
    let line = heuristic_centerline(&s, &lanes, &s.focal_history, &config);
    let first = s.focal_history[0];
    assert!(
        (line[0][0] - (first[0] - 5.0)).abs() < 1e-3,
        "{:?}",
        line[0]
    );
    assert!(line.iter().all(|p| p[1].abs() < 1e-4), "{line:?}");
    assert!(
        line.windows(2)
            .all(|w| (w[1][0] - w[0][0] - 2.0).abs() < 1e-3)
    );
    // The oncoming car's observed points lie on lane 3 (y = 3.5), decreasing x.
    let oncoming = &s.neighbour_history[1];
    let other = heuristic_centerline(&s, &lanes, oncoming, &config);
    assert!(other.iter().all(|p| (p[1] - 3.5).abs() < 1e-4));
    assert!(other[1][0] < other[0][0]);
    // Observed points on the bend choose the left turn.
    let bend: Vec<[f32; 2]> = (0..OBS)
        .map(|i| {
            let a = (0.3 + 0.05 * i as f32) * std::f32::consts::FRAC_PI_2;
            [30.0 * a.sin(), 30.0 * (1.0 - a.cos())]
        })
        .collect();
    let turning = heuristic_centerline(&s, &lanes, &bend, &config);
    let end = turning[turning.len() - 1];
    assert!(end[1] > 20.0, "{end:?}");
    // No lanes: a straight line through the last point along the motion.
    let bare = sample("bare".into(), s.focal_history.clone(), vec![[0.0; 2]; PRED]);
    let straight =
        heuristic_centerline(&bare, &lane_polylines(&bare), &bare.focal_history, &config);
    assert_eq!(straight.len(), config.max_points);
    assert!(straight.iter().all(|p| p[1].abs() < 1e-4));

    // Windows: from the point nearest the position to the one nearest the
    // waypoint, both included, in either direction.
    let hand: Vec<[f32; 2]> = (0..10).map(|i| [i as f32, 0.0]).collect();
    assert_eq!(closest(&hand, [3.4, 2.0]), 3);
    let (points, rows) = windows(
        &[&hand, &hand, &hand],
        &[[2.1, 0.0], [7.0, 1.0], [4.0, 0.0]],
        &[[5.2, 0.0], [4.9, -1.0], [4.2, 3.0]],
    );
    assert_eq!(points, vec![2, 3, 4, 5, 7, 6, 5, 4]);
    assert_eq!(rows, vec![0, 0, 0, 0, 1, 1, 1, 2]);
}

#[test]
fn the_frame_puts_the_first_point_at_the_origin_and_the_last_on_x() {
    let mut s = scene(0, 2.0, 0.0);
    // Turn the sample by 30° so WIMP's frame has something to undo.
    let (c, si) = (0.5f32.cos(), 0.5f32.sin());
    let r = |p: [f32; 2]| [c * p[0] - si * p[1] + 3.0, si * p[0] + c * p[1] - 1.0];
    s.focal_history = s.focal_history.iter().map(|&p| r(p)).collect();
    let built = WimpScene::build(&s, &WimpConfig::default());
    let first = built.positions[0];
    let last = built.positions[OBS - 1];
    assert!(first[0].abs() < 1e-5 && first[1].abs() < 1e-5);
    assert!(last[0] > 0.0 && last[1].abs() < 1e-4, "{last:?}");
    for (t, &p) in s.focal_history.iter().enumerate() {
        let back = built.frame.to_sample(built.positions[t]);
        assert!((back[0] - p[0]).abs() < 1e-4 && (back[1] - p[1]).abs() < 1e-4);
    }
    // A lane frame is used as it is, and never rotated.
    let mut frenet = scene(1, 2.0, 0.0);
    frenet.frame = prep::Frame::Frenet;
    let lane = WimpScene::build(&frenet, &WimpConfig::default());
    assert_eq!(lane.positions[..OBS], frenet.focal_history[..]);
    let mut rng = common::SplitMix64::new(4);
    let noisy = lane.augmented(&mut rng, 27.0, 1.0);
    let shift = [
        noisy.positions[0][0] - lane.positions[0][0],
        noisy.positions[0][1] - lane.positions[0][1],
    ];
    for (a, b) in lane.positions.iter().zip(&noisy.positions) {
        assert!((b[0] - a[0] - shift[0]).abs() < 1e-4 && (b[1] - a[1] - shift[1]).abs() < 1e-4);
    }
    assert!(shift[0].abs() <= 1.0 && shift[1].abs() <= 1.0);
}

#[test]
fn every_parameter_gets_a_gradient() {
    let device = training_device();
    let config = WimpConfig {
        layers: 2,
        dropout: 0.0,
        ..small()
    };
    let model = seeded_init::<Wimp>(&config, SHAPE, 1, &device);
    let samples: Vec<Sample> = (0..8)
        .map(|i| scene(i, 1.0 + 0.5 * i as f32, 0.5))
        .collect();
    let data = Wimp::prepare(&config, &samples, SHAPE).expect("prepare");
    let loss = model.loss(
        &data,
        &(0..8).collect::<Vec<_>>(),
        models::TrainStep::default(),
        &device,
    );
    let (count, zero) = support::params_without_gradient(&model, &loss.backward());
    assert!(count > 50, "{count} parameters");
    assert!(zero.is_empty(), "no gradient for {zero:?}");
}

#[test]
fn overfits_one_batch() {
    let device = training_device();
    let config = WimpConfig {
        dropout: 0.0,
        augment_rotation_deg: 0.0,
        augment_shift_m: 0.0,
        ..small()
    };
    let model = seeded_init::<Wimp>(&config, SHAPE, 2, &device);
    let samples: Vec<Sample> = (0..8)
        .map(|i| scene(i, 1.0 + 0.4 * i as f32, if i % 2 == 0 { 1.0 } else { -1.0 }))
        .collect();
    let data = Wimp::prepare(&config, &samples, SHAPE).expect("prepare");
    let idx: Vec<usize> = (0..8).collect();
    let min_fde = |model: &Wimp| {
        let e = model.validate(&data, &idx, &device);
        e.iter().map(|e| e.fde_m).sum::<f64>() / e.len() as f64
    };
    let before = min_fde(&model);
    let (model, first_loss, last_loss) = support::overfit(model, &data, &idx, 6e-3);
    let after = min_fde(&model);
    // Measured: loss 12.09 -> 2.38, minFDE 0.61 m (from the constant-velocity
    // start's); the curving futures need offsets that grow along the horizon.
    assert!(
        last_loss < 0.25 * first_loss,
        "loss {first_loss} -> {last_loss}"
    );
    assert!(
        after < 1.0 && after < 0.5 * before,
        "minFDE {before} -> {after} m"
    );
}

#[test]
fn batch_mates_and_padding_change_nothing() {
    let device = training_device();
    let model = seeded_init::<Wimp>(&small(), SHAPE, 3, &device);
    let a = scene(0, 4.0, 0.3);
    // A batch mate with more agents and longer centerlines pads the batch.
    let mut big = scene(1, 6.0, -0.5);
    for k in 0..5 {
        big.neighbour_ids.push(format!("extra{k}"));
        big.neighbour_history
            .push((0..OBS).map(|t| [-30.0 + 2.0 * t as f32, 3.5]).collect());
        big.neighbour_history_mask.push(vec![true; OBS]);
        big.neighbour_future.push(vec![[-30.0, 3.5]; PRED]);
        big.neighbour_future_mask.push(vec![true; PRED]);
    }
    let alone = forecast_points(&model, &[&a]);
    let together = forecast_points(&model, &[&big, &a, &big]);
    assert!(
        close(&alone[0], &together[1]),
        "a batch mate changed a prediction"
    );
    // A neighbour never observed is no agent.
    let mut hidden = a.clone();
    hidden.neighbour_ids.push("gone".into());
    hidden.neighbour_history.push(vec![[0.0, 0.0]; OBS]);
    hidden.neighbour_history_mask.push(vec![false; OBS]);
    hidden.neighbour_future.push(vec![[0.0, 0.0]; PRED]);
    hidden.neighbour_future_mask.push(vec![false; PRED]);
    assert!(close(&alone[0], &forecast_points(&model, &[&hidden])[0]));
    // Probabilities: a softmax over the mixtures, most probable first.
    let f = model.forecast(&[&a], 6, &device).expect("forecast");
    assert_eq!(f[0].probabilities.as_ref().map(Vec::len), Some(6));
    support::assert_sorted_probabilities(&f[0]);
}

#[test]
fn training_is_deterministic() {
    let train_set: Vec<Sample> = (0..12)
        .map(|i| scene(i, 3.0 + 0.5 * i as f32, 0.3))
        .collect();
    let val_set: Vec<Sample> = (0..4).map(|i| scene(50 + i, 4.0, -0.3)).collect();
    let config = TrainConfig {
        model: small(),
        epochs: 2,
        batch_size: 4,
        ..TrainConfig::default()
    };
    support::trains_deterministically::<Wimp>(&config, &train_set, &val_set);
}

#[test]
fn too_few_observed_steps_are_refused() {
    let short = DataShape {
        obs_steps: 4,
        pred_steps: PRED,
    };
    let s = sample("short".into(), vec![[0.0, 0.0]; 4], vec![[1.0, 0.0]; PRED]);
    let err = Wimp::prepare(&small(), &[s], short).expect_err("refused");
    assert!(err.to_string().contains("observed steps"), "{err}");
}
