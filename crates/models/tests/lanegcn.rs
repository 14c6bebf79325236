//! LaneGCN: the reference parameter count, the lane graph (dilations against
//! boolean matrix powers, cross-lane edges), the FPN's interpolation, gradients
//! reaching every weight, overfitting one batch, padding invariance and
//! deterministic training.

use models::batch::Edges;
use models::config::{LrSchedule, TrainConfig};
use models::lanegcn::graph::dilate;
use models::lanegcn::layers::interpolation_matrix;
use models::lanegcn::{LaneGcn, LaneGcnConfig, SceneGraph};
use models::network::{DataShape, Network};
use models::train::{seeded_init, training_device};
use prep::{LaneAttributes, Sample};

mod support;
use support::{close, forecast_points, sample};

const OBS: usize = 6;
const PRED: usize = 4;

const SHAPE: DataShape = DataShape {
    obs_steps: OBS,
    pred_steps: PRED,
};

/// Three lanes of 4 m segments: lane 0 (x −20…20, y 0) leads into lane 1
/// (x 20…60, y 0); lane 2 (x −20…60, y 3.5) is lane 0's and lane 1's left
/// neighbour, and they are its right neighbours.
fn add_lanes(s: &mut Sample) {
    let lanes: [(f32, f32, f32); 3] = [(-20.0, 20.0, 0.0), (20.0, 60.0, 0.0), (-20.0, 60.0, 3.5)];
    for (lane, &(x0, x1, y)) in lanes.iter().enumerate() {
        let mut x = x0;
        while x < x1 {
            s.lane_vectors.push([x, y, x + 4.0, y]);
            s.lane_of_vector.push(lane as u32);
            x += 4.0;
        }
    }
    s.lane_attributes = vec![
        LaneAttributes {
            lane_id: 10,
            successors: vec![1],
            left: Some(2),
            ..LaneAttributes::default()
        },
        LaneAttributes {
            lane_id: 11,
            predecessors: vec![0],
            left: Some(2),
            turn: 1,
            ..LaneAttributes::default()
        },
        LaneAttributes {
            lane_id: 12,
            right: Some(0),
            is_intersection: true,
            ..LaneAttributes::default()
        },
    ];
}

/// A focal agent along +x at `speed` (bending by `turn`), a leader, and an
/// oncoming car in the left lane.
fn scene(id: usize, speed: f32, turn: f32) -> Sample {
    let path = |x0: f32, y: f32, v: f32, steps: std::ops::Range<usize>| -> Vec<[f32; 2]> {
        steps
            .map(|t| {
                let x = x0 + v * (t as f32 - (OBS - 1) as f32);
                [x, y + turn * (x - x0).max(0.0).powi(2) * 0.02]
            })
            .collect()
    };
    let mut s = sample(
        format!("s{id}"),
        path(0.0, 0.0, speed, 0..OBS),
        path(0.0, 0.0, speed, OBS..OBS + PRED),
    );
    for (k, (x0, y, v)) in [(12.0, 0.0, speed * 0.9), (40.0, 3.5, -6.0)]
        .into_iter()
        .enumerate()
    {
        s.neighbour_ids.push(format!("n{k}"));
        s.neighbour_history.push(path(x0, y, v, 0..OBS));
        s.neighbour_history_mask.push(vec![true; OBS]);
        s.neighbour_future.push(path(x0, y, v, OBS..OBS + PRED));
        s.neighbour_future_mask.push(vec![true; PRED]);
    }
    add_lanes(&mut s);
    s
}

/// `s` turned by `angle` about the origin.
fn rotated(s: &Sample, angle: f32) -> Sample {
    let (c, si) = (angle.cos(), angle.sin());
    let r = |p: [f32; 2]| [c * p[0] - si * p[1], si * p[0] + c * p[1]];
    let turn = |v: &[[f32; 2]]| v.iter().map(|&p| r(p)).collect::<Vec<_>>();
    let mut out = s.clone();
    out.focal_history = turn(&s.focal_history);
    out.focal_future = s.focal_future.as_deref().map(turn);
    out.neighbour_history = s.neighbour_history.iter().map(|h| turn(h)).collect();
    out.neighbour_future = s.neighbour_future.iter().map(|h| turn(h)).collect();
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

fn small() -> LaneGcnConfig {
    LaneGcnConfig {
        channels: 16,
        actor_widths: vec![8, 16],
        actor_blocks: 1,
        scales: 2,
        fuse_iterations: 1,
        att_layers: 1,
        ..LaneGcnConfig::default()
    }
}

#[test]
fn the_paper_config_has_the_reference_parameter_count() {
    let [paper, cpu] = support::preset_parameters("lanegcn", ["lanegcn", "cpu"]);
    // uber-research/LaneGCN's `Net` has 3,701,161 parameters.
    let reference = 3_701_161.0;
    let rel = (paper as f64 - reference).abs() / reference;
    assert!(rel < 0.02, "{paper} parameters");
    assert!(cpu < paper / 5, "{cpu}");
}

/// Dense boolean matrix product.
fn product(a: &[Vec<bool>], b: &[Vec<bool>]) -> Vec<Vec<bool>> {
    let n = a.len();
    (0..n)
        .map(|i| (0..n).map(|j| (0..n).any(|k| a[i][k] && b[k][j])).collect())
        .collect()
}

fn dense(e: &Edges, n: usize) -> Vec<Vec<bool>> {
    let mut m = vec![vec![false; n]; n];
    for (&u, &v) in e.dst.iter().zip(&e.src) {
        m[u as usize][v as usize] = true;
    }
    m
}

#[test]
fn dilated_edges_are_boolean_matrix_powers() {
    // A chain 0 → 1 → … → 9 with a fork 4 → 10 → 11 and a loop 11 → 2.
    let n = 12;
    let mut adj = vec![Vec::new(); n];
    for u in 1..10u32 {
        adj[u as usize].push(u - 1);
    }
    adj[10].push(4);
    adj[11].push(10);
    adj[2].push(11);
    let scales = 4;
    let dilated = dilate(&adj, n, scales);
    let mut a = vec![vec![false; n]; n];
    for (u, list) in adj.iter().enumerate() {
        for &v in list {
            a[u][v as usize] = true;
        }
    }
    let mut power = a.clone();
    for (i, e) in dilated.iter().enumerate() {
        if i > 0 {
            power = product(&power, &power);
        }
        assert_eq!(dense(e, n), power, "scale {i} (2^{i} steps)");
        let mut pairs: Vec<(u32, u32)> = e.dst.iter().copied().zip(e.src.iter().copied()).collect();
        let len = pairs.len();
        pairs.dedup();
        assert_eq!(pairs.len(), len, "no duplicate edge at scale {i}");
    }
    assert!(!dilated[3].is_empty(), "8 steps back exist in a 10-chain");
}

#[test]
fn the_lane_graph_follows_lanegcn() {
    let s = scene(0, 4.0, 0.0);
    let g = SceneGraph::build(&s, &LaneGcnConfig::default().graph(), OBS, PRED);
    // 10 + 10 + 20 nodes, midpoints and vectors of the 4 m segments.
    assert_eq!(g.nodes(), 40);
    assert_eq!(g.node_ctrs[0], [-18.0, 0.0]);
    assert_eq!(g.node_feats[0], [4.0, 0.0]);
    // Within a lane each node reads its predecessor; lane 1's first node (10)
    // reads lane 0's last (9); lane 0's last reads lane 1's first as successor.
    let pre = &g.pre[0];
    let reads = |e: &Edges, u: u32| -> Vec<u32> {
        e.dst
            .iter()
            .zip(&e.src)
            .filter(|(d, _)| **d == u)
            .map(|(_, s)| *s)
            .collect()
    };
    assert_eq!(reads(pre, 5), vec![4]);
    assert_eq!(reads(pre, 10), vec![9]);
    assert_eq!(
        reads(pre, 20),
        Vec::<u32>::new(),
        "lane 2 has no predecessor"
    );
    assert_eq!(reads(&g.suc[0], 9), vec![10]);
    assert_eq!(reads(&g.pre[1], 11), vec![9], "two steps back across lanes");
    // Left: each node of lanes 0 and 1 reads the nearest node of lane 2 (3.5 m);
    // right: lane 2's nodes read lane 0 only (lane 1 is not its right neighbour).
    assert_eq!(g.left.len(), 20);
    assert_eq!(reads(&g.left, 0), vec![20]);
    assert_eq!(reads(&g.left, 15), vec![35]);
    assert_eq!(reads(&g.right, 20), vec![0]);
    // The neighbour's successors are candidates too (LaneGCN's `preprocess`):
    // lane 2's node 30 (x = 22) reads lane 1's first node, 3.5 m to its right.
    assert_eq!(reads(&g.right, 30), vec![10]);
    assert_eq!(g.right.len(), 20);
    // Turn / control / intersection attributes per node.
    assert_eq!(g.node_meta[10], [0.0, 1.0, 0.0, 0.0]);
    assert_eq!(g.node_meta[20], [0.0, 0.0, 0.0, 1.0]);
    // Actors: all three are observed at the last step; Δ = 0 at the first step.
    assert_eq!(g.actors, 3);
    assert_eq!(g.actor_ctrs[0], [0.0, 0.0]);
    assert_eq!(&g.actor_features[0..2], &[0.0, 4.0]);
    assert_eq!(g.actor_features[2 * OBS], 1.0, "valid");
    // Attention pairs: actor ← actor includes itself; map ← actor within 7 m.
    assert_eq!(g.actor_to_actor.len(), 9);
    for (&node, &actor) in g.actor_to_map.dst.iter().zip(&g.actor_to_map.src) {
        let (p, q) = (g.node_ctrs[node as usize], g.actor_ctrs[actor as usize]);
        assert!((p[0] - q[0]).hypot(p[1] - q[1]) <= 7.0 + 1e-5);
    }
}

#[test]
fn a_truncated_lane_is_not_linked_at_its_cut_end() {
    // Lane 1 first (nodes 0–9), then lane 0 cut after 5 nodes (x −20…0).
    let mut s = scene(0, 4.0, 0.0);
    let order: Vec<usize> = (10..20).chain(0..10).chain(20..40).collect();
    s.lane_vectors = order.iter().map(|&v| s.lane_vectors[v]).collect();
    s.lane_of_vector = order.iter().map(|&v| s.lane_of_vector[v]).collect();
    let config = LaneGcnConfig {
        max_lane_nodes: 15,
        ..LaneGcnConfig::default()
    };
    let g = SceneGraph::build(&s, &config.graph(), OBS, PRED);
    assert_eq!((g.nodes(), g.truncated_nodes), (15, 25));
    // Lane 1 does not read lane 0's last kept node (x = −2 m is not its end),
    // and that node does not lead into lane 1.
    assert!(!g.pre[0].dst.contains(&0), "{:?}", g.pre[0]);
    assert!(!g.suc[0].dst.contains(&14), "{:?}", g.suc[0]);
    // Within the cut lane its nodes still chain.
    assert!(
        g.pre[0]
            .dst
            .iter()
            .zip(&g.pre[0].src)
            .any(|(&u, &v)| (u, v) == (14, 13))
    );
    assert!(g.left.is_empty(), "lane 2 is not in the sample");
}

#[test]
fn upsampling_matches_pytorch_linear_without_align_corners() {
    // F.interpolate([1, 2], scale_factor=2, mode="linear", align_corners=False)
    // = [1, 1.25, 1.75, 2].
    let w = interpolation_matrix(2, 4);
    let x = [1.0f32, 2.0];
    let y: Vec<f32> = (0..4).map(|i| x[0] * w[i] + x[1] * w[4 + i]).collect();
    assert_eq!(y, vec![1.0, 1.25, 1.75, 2.0]);
    // Odd lengths (50 observed steps: 25 → 50 and 13 → 25) keep each column a
    // convex combination.
    let w = interpolation_matrix(13, 25);
    for i in 0..25 {
        let col: f32 = (0..13).map(|r| w[r * 25 + i]).sum();
        assert!((col - 1.0).abs() < 1e-6);
    }
}

#[test]
fn every_parameter_gets_a_gradient() {
    let device = training_device();
    let config = small();
    let model = seeded_init::<LaneGcn>(&config, SHAPE, 1, &device);
    // Slow actors: every endpoint starts within LaneGCN's 2 m of some mode, so
    // the score loss is on, and each of the 6 modes is the best of some actor.
    // The scenes are turned to 16 headings so that the futures point every way.
    let samples: Vec<Sample> = (0..16)
        .map(|i| {
            let s = scene(i, 0.1 + 0.02 * i as f32, 0.0);
            rotated(&s, i as f32 * std::f32::consts::PI / 8.0)
        })
        .collect();
    let data = LaneGcn::prepare(&config, &samples, SHAPE).expect("prepare");
    let loss = model.loss(
        &data,
        &(0..16).collect::<Vec<_>>(),
        models::TrainStep::default(),
        &device,
    );
    let (count, mut zero) = support::params_without_gradient(&model, &loss.backward());
    assert!(count > 60, "{count} parameters");
    // The score head's bias (`[1]`): the max-margin loss sees score differences
    // only, so its gradient is zero by construction, as in the reference (up to
    // rounding). Every other weight must receive one.
    if let Some(i) = zero.iter().position(|z| z == "[1]") {
        zero.remove(i);
    }
    assert!(zero.is_empty(), "no gradient for {zero:?}");
}

#[test]
fn overfits_one_batch() {
    let device = training_device();
    let config = small();
    let model = seeded_init::<LaneGcn>(&config, SHAPE, 2, &device);
    let samples: Vec<Sample> = (0..8)
        .map(|i| scene(i, 1.0 + 0.4 * i as f32, if i % 2 == 0 { 1.0 } else { -1.0 }))
        .collect();
    let data = LaneGcn::prepare(&config, &samples, SHAPE).expect("prepare");
    let idx: Vec<usize> = (0..8).collect();
    let (model, first_loss, last_loss) = support::overfit(model, &data, &idx, 6e-3);
    assert!(
        last_loss < 0.1 * first_loss,
        "loss {first_loss} -> {last_loss}"
    );
    let after: Vec<f64> = model
        .validate(&data, &idx, &device)
        .iter()
        .map(|e| e.fde_m)
        .collect();
    let mean = after.iter().sum::<f64>() / 8.0;
    assert!(mean < 0.3, "minFDE after overfitting {mean} m");
}

#[test]
fn batch_mates_and_unobserved_agents_change_nothing() {
    let device = training_device();
    let model = seeded_init::<LaneGcn>(&small(), SHAPE, 3, &device);
    let a = scene(0, 4.0, 0.3);
    let mut big = scene(1, 6.0, -0.5);
    for k in 0..5 {
        big.neighbour_ids.push(format!("extra{k}"));
        big.neighbour_history
            .push(vec![[-30.0 + k as f32, 3.5]; OBS]);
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
    // An agent not observed at the last step is no actor.
    let mut hidden = a.clone();
    hidden.neighbour_ids.push("gone".into());
    hidden.neighbour_history.push(vec![[2.0, 1.0]; OBS]);
    let mut mask = vec![true; OBS];
    mask[OBS - 1] = false;
    hidden.neighbour_history_mask.push(mask);
    hidden.neighbour_future.push(vec![[0.0, 0.0]; PRED]);
    hidden.neighbour_future_mask.push(vec![false; PRED]);
    assert!(close(&alone[0], &forecast_points(&model, &[&hidden])[0]));
    // A lane far from every actor and linked to no lane of the scene is never read.
    let mut far = a.clone();
    for v in 0..5 {
        let x = 300.0 + 4.0 * v as f32;
        far.lane_vectors.push([x, 300.0, x + 4.0, 300.0]);
        far.lane_of_vector.push(3);
    }
    far.lane_attributes.push(LaneAttributes::default());
    assert!(close(&alone[0], &forecast_points(&model, &[&far])[0]));
    // Probabilities: a softmax over the scores, most probable first.
    let f = model.forecast(&[&a], 6, &device).expect("forecast");
    support::assert_sorted_probabilities(&f[0]);
}

#[test]
fn training_is_deterministic_and_uses_lanegcns_schedule() {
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
    support::trains_deterministically::<LaneGcn>(&config, &train_set, &val_set);
    // Adam, a tenth of the rate from epoch 32 of 36, batch 32.
    let defaults = TrainConfig::<LaneGcnConfig> {
        epochs: 36,
        ..TrainConfig::default()
    };
    assert_eq!(defaults.lr_schedule, LrSchedule::StepDrop);
    assert_eq!((defaults.batch_size, defaults.weight_decay), (32, 0.0));
    let lr = defaults.learning_rate;
    assert_eq!(defaults.learning_rate_at(31), lr);
    assert!((defaults.learning_rate_at(32) - 0.1 * lr).abs() < 1e-12);
}
