//! The realism layer: each model follows its definition, the timing fit recovers
//! known parameters, `--clean` is the old benchmark, `synth.json` records every
//! parameter, and the fitted defaults match the real Argoverse 1 samples'
//! motion at 0.1, 0.5 and 1 s.

use std::path::Path;

use common::SplitMix64;
use frenet::Point2;
use scene::DatasetKind;
use scene::dataset::{self, ReadOptions};
use synth::realism::{NoiseModel, Realism, TimingModel, VisibilityModel};
use synth::stats::{HORIZONS, motion_stats_at};
use synth::{Family, SynthConfig};

fn read_back(dir: &Path) -> Vec<scene::Scenario> {
    let files = dataset::list_files(&dir.join("data"), DatasetKind::Av1).expect("list");
    files
        .iter()
        .flat_map(|f| {
            dataset::read_file(f, DatasetKind::Av1, &ReadOptions::default()).expect("read")
        })
        .collect()
}

#[test]
fn timing_draws_follow_the_model() {
    let mut rng = SplitMix64::new(1);
    let clean = TimingModel::CLEAN.draw(&mut rng, 50);
    for (k, t) in clean.iter().enumerate() {
        assert!((t - 0.1 * k as f64).abs() < 1e-9, "clean frame {k} at {t}");
    }
    let lagging = TimingModel {
        lag_prob: 1.0,
        lag_log_mean: 0.4,
        lag_log_std: 0.0,
        lag_drift_std: 0.0,
        ..TimingModel::CLEAN
    };
    let t = lagging.draw(&mut rng, 50);
    for w in t.windows(2) {
        assert!(((w[1] - w[0]) - 0.1 * 0.4f64.exp()).abs() < 1e-9);
    }
    let fitted = synth::realism::FITTED_TIMING;
    for _ in 0..500 {
        let t = fitted.draw(&mut rng, 50);
        assert_eq!(t[0], 0.0);
        assert!(t.windows(2).all(|w| w[1] > w[0]), "{t:?}");
    }
}

#[test]
fn the_timing_fit_recovers_known_parameters() {
    let truth = TimingModel {
        period_s: 0.1,
        jitter_s: 0.003,
        drop_prob: 0.01,
        lag_prob: 0.3,
        lag_log_mean: 0.5,
        lag_log_std: 0.2,
        lag_drift_std: 0.1,
        lag_drift_corr: 0.7,
    };
    let mut rng = SplitMix64::new(9);
    let stamps: Vec<Vec<f64>> = (0..3000).map(|_| truth.draw(&mut rng, 50)).collect();
    let fit = synth::fit::fit_timing(&stamps, 0.1);
    let close = |name: &str, got: f64, want: f64, tol: f64| {
        assert!(
            (got - want).abs() <= tol,
            "{name}: fitted {got}, true {want}"
        );
    };
    close("lag_prob", fit.lag_prob, truth.lag_prob, 0.03);
    close("lag_log_mean", fit.lag_log_mean, truth.lag_log_mean, 0.03);
    close("lag_log_std", fit.lag_log_std, truth.lag_log_std, 0.03);
    close(
        "lag_drift_std",
        fit.lag_drift_std,
        truth.lag_drift_std,
        0.02,
    );
    close(
        "lag_drift_corr",
        fit.lag_drift_corr,
        truth.lag_drift_corr,
        0.1,
    );
    close("jitter_s", fit.jitter_s, truth.jitter_s, 0.0006);
    close("drop_prob", fit.drop_prob, truth.drop_prob, 0.004);
}

#[test]
fn gauss_markov_noise_has_its_variance_and_correlation() {
    let model = NoiseModel {
        along_m: 0.3,
        across_m: 0.1,
        tau_s: 0.5,
        white_m: 0.0,
        av_white_m: 0.0,
    };
    let times: Vec<f64> = (0..50).map(|k| 0.1 * k as f64).collect();
    // Driving along +y: along-heading error is in y, across in x.
    let poses: Vec<Option<(Point2, f64)>> = times
        .iter()
        .map(|&t| Some((Point2::new(0.0, 10.0 * t), std::f64::consts::FRAC_PI_2)))
        .collect();
    let mut rng = SplitMix64::new(4);
    let (mut yy, mut xx, mut lag5, mut n) = (0.0, 0.0, 0.0, 0.0);
    for _ in 0..4000 {
        let noisy = model.apply(&mut rng, &times, &poses, false);
        let err: Vec<(f64, f64)> = noisy
            .iter()
            .zip(&poses)
            .map(|(p, q)| {
                let (p, q) = (p.expect("noisy"), q.expect("pose").0);
                (p.x - q.x, p.y - q.y)
            })
            .collect();
        for k in [10usize, 30] {
            yy += err[k].1 * err[k].1;
            xx += err[k].0 * err[k].0;
            lag5 += err[k].1 * err[k + 5].1;
            n += 1.0;
        }
    }
    let (sa, sc) = ((yy / n).sqrt(), (xx / n).sqrt());
    assert!((sa - 0.3).abs() < 0.015, "along std {sa}");
    assert!((sc - 0.1).abs() < 0.005, "across std {sc}");
    let rho = lag5 / yy;
    assert!(
        (rho - (-0.5f64 / 0.5).exp()).abs() < 0.05,
        "lag-0.5 s correlation {rho}"
    );
    // The AV gets only its white noise.
    let av = NoiseModel {
        av_white_m: 0.0,
        ..model
    }
    .apply(&mut rng, &times, &poses, true);
    assert!(
        av.iter()
            .zip(&poses)
            .all(|(p, q)| p.expect("av") == q.expect("pose").0)
    );
}

#[test]
fn visibility_breaks_tracks_by_range_and_loss() {
    let av = vec![Point2::new(0.0, 0.0); 50];
    let near: Vec<Option<Point2>> = (0..50).map(|_| Some(Point2::new(10.0, 0.0))).collect();
    let mut rng = SplitMix64::new(2);
    assert!(
        VisibilityModel::CLEAN
            .apply(&mut rng, &near, &av)
            .iter()
            .all(|f| *f == Some(0))
    );
    // Leaving the range ends the track; coming back needs a reacquisition.
    let model = VisibilityModel {
        range_m: 50.0,
        loss_near: 0.0,
        loss_far: 0.0,
        reacquire: 1.0,
        new_id: 1.0,
    };
    let away: Vec<Option<Point2>> = (0..50)
        .map(|k| {
            Some(Point2::new(
                if (20..30).contains(&k) { 80.0 } else { 10.0 },
                0.0,
            ))
        })
        .collect();
    let f = model.apply(&mut rng, &away, &av);
    assert!(f[..20].iter().all(|x| *x == Some(0)));
    assert!(f[20..30].iter().all(Option::is_none));
    assert!(f[30..].iter().all(|x| *x == Some(1)), "{f:?}");
    // A lossy tracker fragments a track; with new_id = 0 the fragments share an id (gaps).
    let lossy = VisibilityModel {
        range_m: 100.0,
        loss_near: 0.2,
        loss_far: 0.2,
        reacquire: 0.5,
        new_id: 0.0,
    };
    let f = lossy.apply(&mut rng, &near, &av);
    assert!(f.iter().any(Option::is_none) && f.iter().flatten().all(|&x| x == 0));
}

#[test]
fn clean_is_the_old_benchmark_and_synth_json_records_every_parameter() {
    let dir = tempfile::tempdir().expect("tempdir");
    let clean = SynthConfig {
        scenarios: 40,
        seed: 3,
        realism: Realism::clean(),
        ..SynthConfig::default()
    };
    let report = synth::write_dataset(dir.path(), &clean, false).expect("clean");
    assert!(report.clean);
    assert_eq!(
        report.others.values().sum::<usize>(),
        report.others["vehicle"]
    );
    for s in read_back(dir.path()) {
        assert!(
            s.timestamps_s
                .windows(2)
                .all(|w| (w[1] - w[0] - 0.1).abs() < 1e-6)
        );
        for t in &s.tracks {
            let m = t.valid_mask();
            let first = m.iter().position(|&v| v).expect("observed");
            let last = m.iter().rposition(|&v| v).expect("observed");
            assert!(
                m[first..=last].iter().all(|&v| v),
                "{}: gap in {}",
                s.id,
                t.id
            );
        }
    }
    // Enough networks for every family (12 scenarios each).
    let realistic = SynthConfig {
        scenarios: 120,
        realism: Realism::default(),
        ..clean
    };
    let dir2 = tempfile::tempdir().expect("tempdir");
    let report = synth::write_dataset(dir2.path(), &realistic, false).expect("realistic");
    assert!(!report.clean);
    for kind in ["pedestrian", "cyclist", "parked", "vehicle"] {
        assert!(report.others[kind] > 0, "no {kind}: {:?}", report.others);
    }
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir2.path().join("synth.json")).expect("synth.json"))
            .expect("json");
    let recorded: Realism = serde_json::from_value(json["realism"].clone()).expect("realism");
    assert_eq!(recorded, Realism::default());
    // Focal and AV tracks stay whole; some OTHERS tracks break off mid-scenario.
    let scenes = read_back(dir2.path());
    let mut gaps = 0;
    for s in &scenes {
        for t in &s.tracks {
            let m = t.valid_mask();
            let n = m.iter().filter(|&&v| v).count();
            match t.category {
                scene::TrackCategory::Focal | scene::TrackCategory::Av => {
                    assert_eq!(n, m.len(), "{}: {} not whole", s.id, t.id)
                }
                _ => {
                    let first = m.iter().position(|&v| v).expect("observed");
                    let last = m.iter().rposition(|&v| v).expect("observed");
                    gaps += usize::from(n < last - first + 1);
                }
            }
        }
    }
    assert!(gaps > 0, "no occlusion gap in {} scenes", scenes.len());
}

#[test]
fn fitted_defaults_match_the_real_samples_at_three_horizons() {
    let real_dir =
        common::manifest_dir(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/argoverse1");
    if !real_dir.is_dir() {
        eprintln!("skipped: {} is absent", real_dir.display());
        return;
    }
    let files = dataset::list_files(&real_dir, DatasetKind::Av1).expect("list");
    let real: Vec<scene::Scenario> = files
        .iter()
        .flat_map(|f| {
            dataset::read_file(f, DatasetKind::Av1, &ReadOptions::default()).expect("read")
        })
        .collect();
    let generate = |realism: Realism| {
        let dir = tempfile::tempdir().expect("tempdir");
        let config = SynthConfig {
            scenarios: 400,
            seed: 11,
            families: Family::ALL.to_vec(),
            realism,
            ..SynthConfig::default()
        };
        synth::write_dataset(dir.path(), &config, false).expect("synth");
        read_back(dir.path())
    };
    let (fitted, clean) = (generate(Realism::default()), generate(Realism::clean()));
    for k in HORIZONS {
        let r = motion_stats_at(&real, k);
        let f = motion_stats_at(&fitted, k);
        let c = motion_stats_at(&clean, k);
        let ratio = f.accel_mps2.median / r.accel_mps2.median;
        assert!(
            (0.6..1.6).contains(&ratio),
            "baseline {k}: |accel| median {} synthetic vs {} real",
            f.accel_mps2.median,
            r.accel_mps2.median
        );
        let p95 = f.accel_mps2.p95 / r.accel_mps2.p95;
        assert!((0.6..1.6).contains(&p95), "baseline {k}: p95 ratio {p95}");
        // The clean benchmark was far too smooth (the 4x at 0.5 s).
        if k == 5 {
            assert!(c.accel_mps2.median < 0.5 * r.accel_mps2.median);
        }
    }
}
