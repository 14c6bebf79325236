//! The `frenet-routes` frame (`prep::routes`): its sample is the Frenét+ sample
//! bit for bit plus the Cartesian candidate; P = 0 or P beyond the bound is an
//! error naming the field; every route's view, label and features on real and
//! generated scenes with many candidates; the route classifier against the
//! S1 + S2 order on a generated INTERACTION-format release.

use std::path::Path;

use frenet::Point2;
use prep::routes::{self, FEATURES, RouteClassifier};
use prep::{Frame, NormalizerConfig, PrepError, Sample, SampleTransform, normalize};
use scene::DatasetKind;

mod support;
use support::{interaction_scenes, scenarios, shared_data};

fn all_scenes(tmp: &Path) -> Vec<(String, scene::Scenario)> {
    let mut out: Vec<(String, scene::Scenario)> = interaction_scenes(tmp, 30)
        .into_iter()
        .map(|s| ("interaction".to_string(), s))
        .collect();
    for (sub, kind) in [
        ("argoverse2", DatasetKind::Av2),
        ("argoverse1", DatasetKind::Av1),
        ("commonroad", DatasetKind::CommonRoad),
    ] {
        if let Some(dir) = shared_data(sub) {
            out.extend(
                scenarios(&dir, kind)
                    .into_iter()
                    .map(|s| (sub.to_string(), s)),
            );
        }
    }
    out
}

fn postcard_bytes(s: &Sample) -> Vec<u8> {
    postcard::to_stdvec(s).expect("encode")
}

/// The routes sample with its frame set to Frenét+ and its Cartesian candidate
/// dropped.
fn as_frenet(mut s: Sample) -> Sample {
    s.frame = Frame::Frenet;
    if let SampleTransform::Frenet {
        paths,
        path_lanes,
        scores,
        s_offsets,
        fallback: false,
        ..
    } = &mut s.transform
    {
        paths.pop();
        path_lanes.pop();
        scores.pop();
        s_offsets.pop();
    }
    s
}

#[test]
fn a_routes_sample_is_the_frenet_sample_bit_for_bit_plus_the_cartesian_candidate() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let scenes = all_scenes(tmp.path());
    let mut checked = 0;
    for p in [1, 4] {
        let frenet = NormalizerConfig {
            frame: Frame::Frenet,
            top_k: p,
            ..NormalizerConfig::default()
        };
        let routes = NormalizerConfig {
            frame: Frame::FrenetRoutes,
            top_k: p,
            route_paths: Some(p),
            ..NormalizerConfig::default()
        };
        for (name, scene) in &scenes {
            let (Ok(a), Ok(b)) = (normalize(scene, &frenet), normalize(scene, &routes)) else {
                continue;
            };
            let set = routes::route_set(&b).expect("route set");
            assert_eq!(set.count, b.path_count());
            assert_eq!(
                set.lanes,
                a.path_count() - usize::from(set.cartesian.is_none())
            );
            assert!(
                postcard_bytes(&a) == postcard_bytes(&as_frenet(b)),
                "{name} {}: P = {p} differs from Frenét+",
                scene.id
            );
            checked += 1;
        }
    }
    assert!(checked > 100, "{checked} samples compared");
}

#[test]
fn route_paths_of_zero_or_beyond_the_bound_is_an_error_naming_the_field() {
    for (p, top_k) in [(0, 6), (7, 6), (5, 4)] {
        let config = NormalizerConfig {
            frame: Frame::FrenetRoutes,
            top_k,
            route_paths: Some(p),
            ..NormalizerConfig::default()
        };
        match config.check() {
            Err(PrepError::Config { field, why }) => {
                assert_eq!(field, "route_paths", "{why}");
                assert!(why.contains(&p.to_string()), "{why}");
            }
            other => panic!("route_paths {p}, top_k {top_k}: {other:?}"),
        }
    }
    let ok = NormalizerConfig {
        frame: Frame::FrenetRoutes,
        route_paths: Some(6),
        ..NormalizerConfig::default()
    };
    ok.check().expect("6 of 6 is allowed");
    // Unset, the field leaves the config's JSON (and every cache key) as it was.
    let json = serde_json::to_string(&NormalizerConfig::default()).expect("json");
    assert!(!json.contains("route_paths"), "{json}");
}

fn city(map: &prep::FrameMap, run: &[[f32; 2]]) -> Vec<Point2> {
    run.iter()
        .map(|q| {
            map.to_city([f64::from(q[0]), f64::from(q[1])])
                .expect("to city")
        })
        .collect()
}

#[test]
fn every_route_view_holds_the_same_scene_and_labels_and_features_are_sound() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let scenes = all_scenes(tmp.path());
    let config = NormalizerConfig {
        frame: Frame::FrenetRoutes,
        ..NormalizerConfig::default()
    };
    let (mut samples, mut multi, mut fallbacks, mut cartesian_labels) = (0, 0, 0, 0);
    for (name, scene) in &scenes {
        let Ok(s) = normalize(scene, &config) else {
            continue;
        };
        samples += 1;
        let set = routes::route_set(&s).expect("route set");
        assert!(set.lanes <= prep::DEFAULT_ROUTE_PATHS);
        let views = routes::views(&s).expect("views");
        assert_eq!(views.len(), set.count);
        // View 0 is the sample along its best route, that route alone.
        let mut alone = s.clone();
        if let SampleTransform::Frenet {
            paths,
            path_lanes,
            scores,
            s_offsets,
            ..
        } = &mut alone.transform
        {
            paths.truncate(1);
            path_lanes.truncate(1);
            scores.truncate(1);
            s_offsets.truncate(1);
        }
        assert!(postcard_bytes(&views[0]) == postcard_bytes(&alone));
        assert!(views.iter().all(|v| v.path_count() == 1));
        let truth = city(&s.transform.frame_map(0).expect("map"), &s.focal_history);
        for (k, v) in views.iter().enumerate() {
            let here = city(&v.transform.frame_map(0).expect("map"), &v.focal_history);
            for (a, b) in truth.iter().zip(&here) {
                assert!(
                    a.distance(*b) < 1e-2,
                    "{name} {} view {k}: {a:?} vs {b:?}",
                    s.scenario_id
                );
            }
        }
        let features = routes::features(&s).expect("features");
        assert_eq!(features.len(), set.count);
        assert!(features.iter().flatten().all(|x| x.is_finite()));
        let label = routes::oracle_route(&s).expect("label");
        assert_eq!(label.is_some(), s.focal_future.is_some());
        if let Some(l) = label {
            assert!(l < set.count);
            cartesian_labels += usize::from(Some(l) == set.cartesian);
        }
        if set.cartesian.is_none() {
            fallbacks += 1;
            assert_eq!(set.count, 1, "a fallback sample is its straight path alone");
        }
        multi += usize::from(set.lanes >= 2);
    }
    eprintln!(
        "{samples} samples: {multi} with two or more lane routes, {fallbacks} fallbacks, {cartesian_labels} labelled Cartesian"
    );
    assert!(
        samples > 50 && multi > 10,
        "{samples} samples, {multi} with several routes"
    );
    // A routes sample is refused where a Frenét+ one is expected, and vice versa.
    let frenet = NormalizerConfig::default();
    let plain = scenes
        .iter()
        .find_map(|(_, s)| normalize(s, &frenet).ok())
        .expect("a sample");
    assert!(matches!(
        routes::route_set(&plain),
        Err(PrepError::Config { field: "frame", .. })
    ));
}

#[test]
fn the_route_classifier_beats_or_ties_the_s1_s2_order_where_routes_are_ambiguous() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let scenes = interaction_scenes(tmp.path(), 60);
    let config = NormalizerConfig {
        frame: Frame::FrenetRoutes,
        ..NormalizerConfig::default()
    };
    let mut examples: Vec<(Vec<[f64; FEATURES]>, usize)> = Vec::new();
    for scene in &scenes {
        let Ok(s) = normalize(scene, &config) else {
            continue;
        };
        if let Some(label) = routes::oracle_route(&s).expect("label") {
            examples.push((routes::features(&s).expect("features"), label));
        }
    }
    // Fit on the even scenes, score on the odd ones.
    let (train, test): (Vec<_>, Vec<_>) = examples
        .iter()
        .cloned()
        .enumerate()
        .partition(|(i, _)| i % 2 == 0);
    let train: Vec<_> = train.into_iter().map(|(_, e)| e).collect();
    let test: Vec<_> = test
        .into_iter()
        .filter(|(_, e)| e.0.len() > 1)
        .map(|(_, e)| e)
        .collect();
    let classifier = RouteClassifier::fit(&train);
    assert_eq!(classifier, RouteClassifier::fit(&train), "deterministic");
    let top1 = |pick: &dyn Fn(&[[f64; FEATURES]]) -> usize| {
        test.iter().filter(|(f, l)| pick(f) == *l).count() as f64 / test.len() as f64
    };
    let learned = top1(&|f| routes::argmax(&classifier.probabilities(f)));
    let s1s2 = top1(&|_| 0);
    eprintln!(
        "{} held-out scenes with several routes: learned top-1 {:.3}, S1 + S2 order {:.3} (train top-1 {:.3} on {})",
        test.len(),
        learned,
        s1s2,
        classifier.train_top1,
        classifier.fitted_on
    );
    assert!(test.len() > 50, "{} held-out scenes", test.len());
    assert!(
        learned + 0.02 >= s1s2,
        "learned {learned} vs S1 + S2 {s1s2}"
    );
}
