//! The graph models on the shared real Argoverse 2 scenarios (50 observed + 60
//! future steps at 10 Hz, the map's own lane graph): LaneGCN, HiVT and WIMP
//! train one epoch, predict every scenario in both frames and give finite
//! city-frame modes.
//! Skips with a message when `../shared/data` is absent.

use prep::{Frame, NormalizerConfig, Sample, normalize};
use scene::DatasetKind;
use scene::dataset::{self, ReadOptions};

fn av2_samples(frame: Frame) -> Option<Vec<Sample>> {
    let dir =
        common::manifest_dir(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/argoverse2");
    if !dir.is_dir() {
        eprintln!("SKIP: {} not found", dir.display());
        return None;
    }
    let config = NormalizerConfig {
        frame,
        ..NormalizerConfig::default()
    };
    let files = dataset::list_files(&dir, DatasetKind::Av2).expect("list");
    let samples: Vec<Sample> = files
        .iter()
        .flat_map(|f| {
            dataset::read_file(f, DatasetKind::Av2, &ReadOptions::default()).expect("read")
        })
        .filter(|s| s.has_future())
        .map(|s| normalize(&s, &config).expect("normalize"))
        .collect();
    assert!(!samples.is_empty(), "no AV2 scenario with a future");
    Some(samples)
}

#[test]
fn graph_models_train_and_predict_on_real_av2_scenes() {
    for frame in [Frame::Cartesian, Frame::Frenet] {
        let Some(samples) = av2_samples(frame) else {
            return;
        };
        assert_eq!(samples[0].obs_steps, 50, "AV2 observes 5 s at 10 Hz");
        // The map's topology reaches the samples.
        assert!(
            samples
                .iter()
                .any(|s| s.lane_attributes.iter().any(|a| !a.successors.is_empty())),
            "no lane links in any AV2 sample"
        );
        let refs: Vec<&Sample> = samples.iter().collect();
        for model in ["lanegcn", "hivt", "wimp"] {
            let entry = models::find(model).expect("registered");
            let dir = tempfile::tempdir().expect("tempdir");
            let config = serde_json::json!({"epochs": 1, "batch_size": 4});
            let job = models::TrainJob {
                run: dir.path(),
                config: &config,
                train: &samples,
                val: &samples,
                progress: false,
            };
            let epochs = (entry.train)(&job).unwrap_or_else(|e| panic!("{model}: {e}"));
            assert!(epochs.iter().all(|m| m.train_loss.is_finite()), "{model}");
            let trained = (entry.load)(dir.path()).expect("load");
            let forecasts = trained.predict(&refs, 6).expect("predict");
            for (f, s) in forecasts.iter().zip(&samples) {
                assert_eq!(f.modes.len(), 6, "{model} {frame:?} {}", s.scenario_id);
                let city = f.modes_city(s).expect("to city");
                assert!(
                    city.iter()
                        .flatten()
                        .all(|p| p.x.is_finite() && p.y.is_finite()),
                    "{model} {frame:?} {}: non-finite mode",
                    s.scenario_id
                );
                assert!(city.iter().all(|m| m.len() == 60), "60 future steps");
            }
        }
    }
}
