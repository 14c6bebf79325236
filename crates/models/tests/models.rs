//! Overfitting one batch, checkpoint round trips, resume, determinism, exact
//! nearest neighbours, config checks and the registry. Tiny configurations only.

use models::config::TrainConfig;
use models::data::TrajectorySet;
use models::lstm_ed::{LstmEd, LstmEdConfig};
use models::nearest::NearestNeighbours;
use models::network::{DataShape, Network};
use models::train::{load_model, save_model, train, training_device};
use prep::Sample;

mod support;
use support::sample;

/// `n` synthetic trajectories: constant velocity with a per-sample speed and a
/// gentle per-sample curvature, 8 observed + 6 future steps.
fn toy_set(n: usize, offset: usize) -> Vec<Sample> {
    let (obs, pred) = (8, 6);
    (0..n)
        .map(|i| {
            let v = 0.5 + 0.25 * ((i + offset) % 7) as f32;
            let bend = 0.02 * (((i + offset) % 5) as f32 - 2.0);
            let point = |t: usize| {
                let t = t as f32;
                [v * t, bend * t * t]
            };
            sample(
                format!("toy{}", i + offset),
                (0..obs).map(point).collect(),
                (obs..obs + pred).map(point).collect(),
            )
        })
        .collect()
}

fn tiny(epochs: usize) -> TrainConfig<LstmEdConfig> {
    TrainConfig {
        model: LstmEdConfig {
            embedding: 8,
            hidden: 16,
        },
        epochs,
        batch_size: 16,
        learning_rate: 1e-2,
        lr_decay: 0.98,
        ..TrainConfig::default()
    }
}

const SHAPE: DataShape = DataShape {
    obs_steps: 8,
    pred_steps: 6,
};

fn predict_all(model: &LstmEd, samples: &[Sample]) -> Vec<f32> {
    let refs: Vec<&Sample> = samples.iter().collect();
    model
        .forecast(&refs, 6, &training_device())
        .expect("forecast")
        .iter()
        .flat_map(|f| {
            f.modes
                .iter()
                .flat_map(|m| m.points_sample.iter().flatten().copied())
        })
        .collect()
}

#[test]
fn overfits_one_small_batch() {
    let set = toy_set(16, 0);
    let dir = tempfile::tempdir().expect("tempdir");
    let history = train::<LstmEd>(dir.path(), &tiny(150), &set, &set, false).expect("train");
    let (first, last) = (history[0].train_loss, history[history.len() - 1].train_loss);
    assert!(
        last < 0.1 * first,
        "loss fell from {first} to {last}, not by > 90%"
    );
    assert!(
        history
            .iter()
            .all(|m| m.train_loss.is_finite() && m.val_ade_m.is_finite())
    );
}

#[test]
fn checkpoints_round_trip_and_runs_resume_deterministically() {
    let (train_set, val_set) = (toy_set(48, 0), toy_set(16, 100));
    let straight = tempfile::tempdir().expect("tempdir");
    let full =
        train::<LstmEd>(straight.path(), &tiny(6), &train_set, &val_set, false).expect("train");
    assert_eq!(full.len(), 6);
    for f in [
        "config.json",
        "data.json",
        "metrics.jsonl",
        "last.model",
        "last.optim",
        "state.json",
        "best.model",
    ] {
        assert!(straight.path().join(f).is_file(), "missing {f}");
    }

    // Same config twice: same metrics.
    let again = tempfile::tempdir().expect("tempdir");
    let twice =
        train::<LstmEd>(again.path(), &tiny(6), &train_set, &val_set, false).expect("train");
    assert_eq!(
        full.iter()
            .map(|m| (m.train_loss, m.val_ade_m))
            .collect::<Vec<_>>(),
        twice
            .iter()
            .map(|m| (m.train_loss, m.val_ade_m))
            .collect::<Vec<_>>()
    );

    // Interrupted after 3 epochs, then resumed to 6: continues from epoch 4 and
    // ends where the uninterrupted run ended.
    let resumed = tempfile::tempdir().expect("tempdir");
    let part =
        train::<LstmEd>(resumed.path(), &tiny(3), &train_set, &val_set, false).expect("part");
    assert_eq!(part.len(), 3);
    let rest =
        train::<LstmEd>(resumed.path(), &tiny(6), &train_set, &val_set, false).expect("resume");
    assert_eq!(
        rest.iter().map(|m| m.epoch).collect::<Vec<_>>(),
        vec![1, 2, 3, 4, 5, 6]
    );
    // `metrics.jsonl` holds all six epochs, the first invocation's included.
    let recorded = models::train::read_history(resumed.path());
    assert_eq!(
        recorded.iter().map(|m| m.epoch).collect::<Vec<_>>(),
        vec![1, 2, 3, 4, 5, 6]
    );
    for (a, b) in recorded.iter().zip(&rest) {
        assert!((a.seconds - b.seconds).abs() <= 1e-9 * b.seconds.max(1.0));
    }
    for (a, b) in rest.iter().zip(&full) {
        assert!(
            (a.train_loss - b.train_loss).abs() <= 1e-6 * b.train_loss.abs().max(1.0),
            "epoch {}: {} vs {}",
            a.epoch,
            a.train_loss,
            b.train_loss
        );
    }

    // A different config in the same directory is refused.
    let mut other = tiny(6);
    other.learning_rate = 0.5;
    assert!(train::<LstmEd>(resumed.path(), &other, &train_set, &val_set, false).is_err());

    // Checkpoint round trip: identical predictions.
    let device = training_device();
    let model: LstmEd = load_model(
        &tiny(6).model,
        SHAPE,
        &straight.path().join("last.model"),
        &device,
    )
    .expect("load");
    let p1 = predict_all(&model, &val_set);
    let copy = straight.path().join("copy.model");
    save_model(&model, &copy).expect("save");
    let reloaded: LstmEd = load_model(&tiny(6).model, SHAPE, &copy, &device).expect("reload");
    assert_eq!(p1, predict_all(&reloaded, &val_set));
    assert_eq!(p1.len(), val_set.len() * 6 * 2);
}

#[test]
fn nearest_neighbours_are_exact() {
    // Hand-made: histories are constant points at x = i (obs = 2), futures tag the index.
    let n = 10_000;
    let mut set = TrajectorySet {
        obs: 2,
        pred: 1,
        histories: Vec::new(),
        futures: Vec::new(),
        ids: Vec::new(),
    };
    for i in 0..n {
        let x = i as f32;
        set.histories.extend([x, 0.0, x, 0.0]);
        set.futures.extend([x, 1.0]);
        set.ids.push(i.to_string());
    }
    let nn = NearestNeighbours::new(set);
    // Query at x = 4242.4: nearest are 4242, 4243, 4241, 4244, 4240, 4245.
    let q = [4242.4f32, 0.0, 4242.4, 0.0];
    let found: Vec<usize> = nn.query(&q, 6).into_iter().map(|(i, _)| i).collect();
    assert_eq!(found, vec![4242, 4243, 4241, 4244, 4240, 4245]);
    // Ties break by index: x = 10.5 is equidistant from 10 and 11.
    let tie: Vec<usize> = nn
        .query(&[10.5, 0.0, 10.5, 0.0], 2)
        .into_iter()
        .map(|(i, _)| i)
        .collect();
    assert_eq!(tie, vec![10, 11]);
    // Brute force agrees on a random-ish query.
    let q = [777.7f32, 3.0, 778.1, -2.0];
    let mut brute: Vec<(usize, f32)> = (0..n)
        .map(|i| {
            let h = nn.set().history(i);
            (i, h.iter().zip(&q).map(|(a, b)| (a - b) * (a - b)).sum())
        })
        .collect();
    brute.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    assert_eq!(nn.query(&q, 6), brute[..6].to_vec());
    assert_eq!(nn.predict(&q, 1)[0], vec![778.0, 1.0]);
    assert!(nn.query(&[1.0], 3).is_empty(), "wrong query length");
}

/// NN+map in a lane frame spreads its K modes over the kept reference paths:
/// ⌊K / P⌋ each, the first K mod P paths one more, ordered by neighbour rank then
/// path rank; each path's neighbours are searched in that path's own frame.
#[test]
fn nearest_neighbours_spread_their_modes_over_the_reference_paths() {
    use models::Forecaster;
    // Training histories: a point at (x, y) twice; futures tag the sample.
    let mut set = TrajectorySet {
        obs: 2,
        pred: 1,
        histories: Vec::new(),
        futures: Vec::new(),
        ids: Vec::new(),
    };
    for i in 0..200 {
        let (x, y) = ((i % 20) as f32, (i / 20) as f32 - 5.0);
        set.histories.extend([x, y, x, y]);
        set.futures.extend([i as f32, 0.0]);
        set.ids.push(i.to_string());
    }
    // A query at city (5, 2): along path 0 (the x axis) it is (s, d) = (5, 2);
    // along path 1 (the line y = 2) it is (5, 0); path 2 runs along y = -3 (d = 5).
    let line = |y: f64| vec![[-50.0, y], [50.0, y]];
    let mut sample = support::sample("q".into(), vec![[5.0, 2.0]; 2], vec![[0.0, 0.0]]);
    sample.frame = prep::Frame::Frenet;
    sample.transform = prep::SampleTransform::Frenet {
        paths: vec![line(0.0), line(2.0), line(-3.0)],
        path_lanes: vec![vec![1], vec![2], vec![3]],
        scores: vec![0.0, 1.0, 2.0],
        s_offsets: vec![50.0, 50.0, 50.0],
        fallback: false,
        projection: prep::Projection::Interpolated,
    };
    // (x, y) of sample i is (i % 20, i / 20 − 5): the one at (5, 2) is 145, at (5, 0) 105.
    let tags = |f: &models::Forecast| -> Vec<(usize, f32)> {
        f.modes
            .iter()
            .map(|m| (m.path, m.points_sample[0][0]))
            .collect()
    };
    let nn = NearestNeighbours::new(set.clone());
    let f = Forecaster::predict(&nn, &[&sample], 6)
        .expect("predict")
        .remove(0);
    let paths: Vec<usize> = f.modes.iter().map(|m| m.path).collect();
    assert_eq!(paths, vec![0, 1, 2, 0, 1, 2], "{:?}", tags(&f));
    assert_eq!(
        tags(&f)[0],
        (0, 145.0),
        "nearest along the selected path first"
    );
    assert_eq!(tags(&f)[1], (1, 105.0), "path 1's own frame");
    // K = 1: the nearest along the selected path; K = 4 over 3 paths: 2, 1, 1.
    let one = Forecaster::predict(&nn, &[&sample], 1)
        .expect("predict")
        .remove(0);
    assert_eq!(tags(&one), vec![(0, 145.0)]);
    let four = Forecaster::predict(&nn, &[&sample], 4)
        .expect("predict")
        .remove(0);
    let paths: Vec<usize> = four.modes.iter().map(|m| m.path).collect();
    assert_eq!(paths, vec![0, 1, 2, 0]);
    // The single-path rule keeps all K along path 0.
    let single = NearestNeighbours::new(set).with_config(&models::nearest::NnConfig {
        spread_over_paths: false,
    });
    let f = Forecaster::predict(&single, &[&sample], 6)
        .expect("predict")
        .remove(0);
    assert!(f.modes.iter().all(|m| m.path == 0) && f.modes.len() == 6);
}

#[test]
fn config_checks_name_the_field() {
    let cases: &[(&str, &str)] = &[
        (r#"{"model": {"hidden": 0}}"#, "model.hidden"),
        (r#"{"model": {"embedding": 0}}"#, "model.embedding"),
        (r#"{"batch_size": 0}"#, "batch_size"),
        (r#"{"epochs": 0}"#, "epochs"),
        (r#"{"learning_rate": 0.0}"#, "learning_rate"),
        (r#"{"learning_rate": -1e-3}"#, "learning_rate"),
        (r#"{"learning_rate": 1e30}"#, "learning_rate"),
        (r#"{"lr_decay": 1.5}"#, "lr_decay"),
        (r#"{"lr_decay": 0.0}"#, "lr_decay"),
        (r#"{"weight_decay": -0.1}"#, "weight_decay"),
        (r#"{"grad_clip_norm": 0.0}"#, "grad_clip_norm"),
        (r#"{"model": {"hiden": 4}}"#, "hiden"),
        (r#"{"epochs": "ten"}"#, "epochs"),
    ];
    let entry = models::find("lstm-ed").expect("registered");
    for (json, field) in cases {
        let value: serde_json::Value = serde_json::from_str(json).expect("json");
        let err = (entry.resolve)(&value).expect_err(json).to_string();
        assert!(err.contains(field), "{json}: {err} does not name {field}");
    }
    let ok = (entry.resolve)(&serde_json::json!({"epochs": 3})).expect("valid");
    assert_eq!(ok["model"]["hidden"], 16, "defaults filled in: {ok}");
    assert!(models::find("nn").is_ok());
    let unknown = models::find("gpt").err().expect("unknown").to_string();
    assert!(
        unknown.contains("lstm-ed") && unknown.contains("nn"),
        "{unknown}"
    );
}

#[test]
fn every_registered_model_trains_predicts_and_reloads() {
    let (train_set, val_set) = (toy_set(40, 0), toy_set(12, 100));
    let refs: Vec<&Sample> = val_set.iter().collect();
    for entry in models::registry() {
        let dir = tempfile::tempdir().expect("tempdir");
        let config = serde_json::json!({"epochs": 1, "batch_size": 8});
        let job = models::TrainJob {
            run: dir.path(),
            config: &config,
            train: &train_set,
            val: &val_set,
            progress: false,
        };
        (entry.train)(&job).unwrap_or_else(|e| panic!("{}: train: {e}", entry.name));
        let first =
            (entry.load)(dir.path()).unwrap_or_else(|e| panic!("{}: load: {e}", entry.name));
        let a = first.predict(&refs, 6).expect("predict");
        assert_eq!(a.len(), refs.len(), "{}", entry.name);
        for (f, s) in a.iter().zip(&val_set) {
            assert!(!f.modes.is_empty() && f.modes.len() <= 6, "{}", entry.name);
            let city = f.modes_city(s).expect("to city");
            assert!(
                city.iter()
                    .flatten()
                    .all(|p| p.x.is_finite() && p.y.is_finite()),
                "{}: non-finite output",
                entry.name
            );
            assert!(city.iter().all(|m| m.len() == 6), "{}", entry.name);
        }
        let again = (entry.load)(dir.path())
            .expect("reload")
            .predict(&refs, 6)
            .expect("predict");
        assert_eq!(
            a, again,
            "{}: checkpoint round trip changed predictions",
            entry.name
        );
        let presets = (entry.presets)();
        assert!(!presets.is_empty(), "{} has no preset", entry.name);
    }
}

#[test]
fn a_non_finite_loss_stops_training_naming_epoch_and_step() {
    let mut bad = toy_set(16, 0);
    bad[3].focal_future.as_mut().expect("future")[2] = [f32::NAN, 0.0];
    let dir = tempfile::tempdir().expect("tempdir");
    let err = train::<LstmEd>(dir.path(), &tiny(2), &bad, &bad, false)
        .expect_err("NaN loss")
        .to_string();
    assert!(
        err.contains("epoch 1, step") && err.contains("NaN"),
        "{err}"
    );
    assert!(
        !dir.path().join("best.model").exists(),
        "no model from a failed run"
    );
}

#[test]
fn a_corrupt_nn_index_is_refused_naming_the_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    let bad = TrajectorySet {
        obs: 2,
        pred: 1,
        histories: vec![0.0, 0.0, f32::NAN, 1.0],
        futures: vec![1.0, 1.0],
        ids: vec!["a".into()],
    };
    std::fs::write(
        dir.path().join("nn.index"),
        postcard::to_stdvec(&bad).expect("encode"),
    )
    .expect("write");
    let err = (models::find("nn").expect("nn").load)(dir.path())
        .err()
        .expect("refused")
        .to_string();
    assert!(
        err.contains("nn.index") && err.contains("not finite"),
        "{err}"
    );
    let short = TrajectorySet {
        histories: vec![0.0; 3],
        ..bad
    };
    std::fs::write(
        dir.path().join("nn.index"),
        postcard::to_stdvec(&short).expect("encode"),
    )
    .expect("write");
    let err = (models::find("nn").expect("nn").load)(dir.path())
        .err()
        .expect("refused")
        .to_string();
    assert!(err.contains("history"), "{err}");
}

/// Replaces every float weight by NaN.
struct Poison;

impl burn::module::ModuleMapper for Poison {
    fn map_float<const D: usize>(
        &mut self,
        param: burn::module::Param<burn::tensor::Tensor<D>>,
    ) -> burn::module::Param<burn::tensor::Tensor<D>> {
        param.map(|t| t.zeros_like() / 0.0)
    }
}

#[test]
fn a_checkpoint_with_non_finite_weights_is_refused() {
    use burn::module::Module;
    let set = toy_set(16, 0);
    let dir = tempfile::tempdir().expect("tempdir");
    train::<LstmEd>(dir.path(), &tiny(1), &set, &set, false).expect("train");
    let device = training_device();
    let good: LstmEd = load_model(
        &tiny(1).model,
        SHAPE,
        &dir.path().join("best.model"),
        &device,
    )
    .expect("load");
    let poisoned = good.map(&mut Poison);
    let path = dir.path().join("nan.model");
    save_model(&poisoned, &path).expect("save");
    let err = load_model::<LstmEd>(&tiny(1).model, SHAPE, &path, &device)
        .expect_err("refused")
        .to_string();
    assert!(
        err.contains("not finite") && err.contains("nan.model"),
        "{err}"
    );
}

/// Every network of the registry, freshly seeded, holds no lazy parameter: none
/// is left to draw from burn's global generator later, outside the seeding
/// lock (where a run beside it may be drawing), whether or not its minimal
/// forward pass reaches every layer.
#[test]
fn a_seeded_network_has_no_weight_left_to_draw() {
    use models::hivt::{Hivt, HivtConfig};
    use models::lanegcn::{LaneGcn, LaneGcnConfig};
    use models::train::{lazy_parameters, seeded_init};
    use models::wimp::{Wimp, WimpConfig};
    // Only `seeded_init` may build a network: `N::init` draws some weights at
    // once (HiVT's and WIMP's `Tensor::random`), and a draw outside the lock
    // races the other tests' seeded runs.
    fn check<N: Network>(config: &N::Config, name: &str) {
        let device = training_device();
        let seeded = seeded_init::<N>(config, SHAPE, 1, &device);
        assert_eq!(
            lazy_parameters(&seeded),
            0,
            "{name}: lazy after seeded_init"
        );
    }
    check::<LstmEd>(&LstmEdConfig::default(), "lstm-ed");
    check::<Hivt>(&HivtConfig::default(), "hivt");
    check::<Wimp>(&WimpConfig::default(), "wimp");
    check::<LaneGcn>(&LaneGcnConfig::default(), "lanegcn");
}

/// Checkpoints are pinned: `state.json` records each one's SHA-256, a resume
/// or a load refuses one changed since (4 overwritten weight bytes), and a run
/// killed after `state.json` committed its checkpoints but before they took
/// their names resumes exactly as if it had not been.
#[test]
fn a_changed_checkpoint_is_refused_and_a_committed_pending_one_resumes() {
    let (train_set, val_set) = (toy_set(32, 0), toy_set(8, 100));
    let straight = tempfile::tempdir().expect("tempdir");
    let full =
        train::<LstmEd>(straight.path(), &tiny(2), &train_set, &val_set, false).expect("train");

    let killed = tempfile::tempdir().expect("tempdir");
    train::<LstmEd>(killed.path(), &tiny(1), &train_set, &val_set, false).expect("train");
    for name in ["last.model", "last.optim"] {
        std::fs::rename(
            killed.path().join(name),
            killed.path().join(models::train::pending_name(name)),
        )
        .expect("rename");
    }
    let resumed =
        train::<LstmEd>(killed.path(), &tiny(2), &train_set, &val_set, false).expect("resume");
    let losses = |h: &[models::train::EpochMetrics]| -> Vec<(f64, f64)> {
        h.iter().map(|m| (m.train_loss, m.val_ade_m)).collect()
    };
    assert_eq!(losses(&resumed), losses(&full));

    let tampered = tempfile::tempdir().expect("tempdir");
    train::<LstmEd>(tampered.path(), &tiny(1), &train_set, &val_set, false).expect("train");
    for name in ["last.model", "best.model"] {
        let path = tampered.path().join(name);
        let mut bytes = std::fs::read(&path).expect("read");
        let at = bytes.len() - 16;
        bytes[at..at + 4].copy_from_slice(&[0x7f, 0x7f, 0x7f, 0x7f]);
        std::fs::write(&path, bytes).expect("write");
    }
    let err = train::<LstmEd>(tampered.path(), &tiny(2), &train_set, &val_set, false)
        .expect_err("resume refused")
        .to_string();
    assert!(
        err.contains("last.model") && err.contains("changed since training wrote it"),
        "{err}"
    );
    // A finished run asked again trains nothing, and still checks best.model.
    let err = train::<LstmEd>(straight.path(), &tiny(2), &train_set, &val_set, false)
        .map(|_| ())
        .and_then(|()| {
            let path = straight.path().join("best.model");
            let mut bytes = std::fs::read(&path).expect("read");
            let at = bytes.len() - 16;
            bytes[at..at + 4].copy_from_slice(&[0x7f, 0x7f, 0x7f, 0x7f]);
            std::fs::write(&path, bytes).expect("write");
            train::<LstmEd>(straight.path(), &tiny(2), &train_set, &val_set, false).map(|_| ())
        })
        .expect_err("a changed best.model is refused")
        .to_string();
    assert!(err.contains("best.model"), "{err}");
    let err = models::train::Trained::<LstmEd>::load(tampered.path())
        .err()
        .expect("load refused")
        .to_string();
    assert!(err.contains("best.model"), "{err}");
}
