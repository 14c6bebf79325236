//! The shift split: determinism, ratios, feature invariance, and that unseen
//! domains hold road families that are rare in the seen ones.

use std::collections::BTreeMap;
use std::sync::Arc;

use common::SplitMix64;
use frenet::Point2;
use scene::{LaneMap, RawLane};
use shift::{FEATURE_COUNT, Fold, Manifest, Record, SplitConfig, Subset};

/// Records of `n` synthetic scenarios (features from the real synthetic pipeline).
fn synthetic_records(n: usize, seed: u64) -> Vec<Record> {
    let config = synth::SynthConfig {
        seed,
        ..synth::SynthConfig::default()
    };
    let mut out = Vec::new();
    let mut k = 0;
    while out.len() < n {
        let net = synth::network(k, &config);
        k += 1;
        let map = Arc::new(
            scene::av1::parse_map(std::path::Path::new(&net.map_file), &net.map_xml, &net.city)
                .expect("map"),
        );
        for (j, (csv, _)) in net.scenarios.iter().enumerate() {
            let mut s =
                scene::av1::parse_scenario(std::path::Path::new("x.csv"), csv.as_bytes(), None)
                    .expect("scenario");
            s.map = Some(map.clone());
            out.push(Record {
                id: format!("{}_{j}", net.city),
                file: String::new(),
                city: net.city.clone(),
                features: shift::features(&s),
            });
        }
    }
    out.truncate(n);
    out
}

#[test]
fn same_seed_same_manifest_and_ratios_hold() {
    let records = synthetic_records(1500, 4);
    let config = SplitConfig::default();
    let a = Manifest::build(records.clone(), &config).expect("split");
    let mut reversed = records.clone();
    reversed.reverse();
    let b = Manifest::build(reversed, &config).expect("split");
    assert_eq!(
        serde_json::to_string(&a).expect("json"),
        serde_json::to_string(&b).expect("json"),
        "same records and seed (in any order) give the same manifest"
    );
    let c = Manifest::build(
        records,
        &SplitConfig {
            seed: 5,
            ..config.clone()
        },
    )
    .expect("split");
    assert_ne!(
        a.scenarios.iter().map(|e| e.split).collect::<Vec<_>>(),
        c.scenarios.iter().map(|e| e.split).collect::<Vec<_>>()
    );
    assert_eq!(a.centers.len(), 10);
    // Domains are numbered along PC1.
    assert!(a.centers.windows(2).all(|w| w[0][0] <= w[1][0]));
    for (d, n) in a.domain_counts() {
        let members: Vec<_> = a.scenarios.iter().filter(|e| e.domain == d).collect();
        let train = members.iter().filter(|e| e.split == Subset::Train).count();
        let val = members.iter().filter(|e| e.split == Subset::Val).count();
        let report = members
            .iter()
            .filter(|e| e.split == Subset::ValReport)
            .count();
        let test = members.iter().filter(|e| e.split == Subset::Test).count();
        let fold = |f| members.iter().filter(|e| e.fold == Some(f)).count();
        if config.unseen.contains(&d) {
            assert_eq!((train, val, report, test), (0, 0, 0, n));
            // Folds: half each (a gets the odd one).
            assert_eq!((fold(Fold::A), fold(Fold::B)), (n.div_ceil(2), n / 2));
        } else {
            assert_eq!(test, 0);
            assert!(members.iter().all(|e| e.fold.is_none()));
            // The validation part is halved: select gets the larger half.
            assert!(
                val == report || val == report + 1,
                "domain {d}: {val} / {report}"
            );
            assert!(
                (train as f64 - 0.8 * n as f64).abs() <= 1.0,
                "domain {d}: {train} of {n} in train"
            );
        }
    }
    assert!(a.silhouette > 0.0 && a.silhouette <= 1.0);
    // The oracle set: as large as train, all of fold a, the rest from train.
    let oracle = a.oracle_train().expect("folds");
    let train: Vec<&str> = a
        .scenarios
        .iter()
        .filter(|e| e.split == Subset::Train)
        .map(|e| e.id.as_str())
        .collect();
    let fold_a = a
        .scenarios
        .iter()
        .filter(|e| e.fold == Some(Fold::A))
        .count();
    assert_eq!(oracle.len(), train.len());
    assert_eq!(
        oracle.iter().filter(|e| e.fold == Some(Fold::A)).count(),
        fold_a
    );
    assert_eq!(
        oracle
            .iter()
            .filter(|e| train.contains(&e.id.as_str()))
            .count(),
        train.len() - fold_a
    );
    assert!(oracle.iter().all(|e| e.fold != Some(Fold::B)));
    assert_eq!(
        a.fold_b_ids().len(),
        a.scenarios
            .iter()
            .filter(|e| e.fold == Some(Fold::B))
            .count()
    );
    // A manifest written before folds existed reads back without them.
    let mut old: serde_json::Value = serde_json::to_value(&a).expect("json");
    for e in old["scenarios"].as_array_mut().expect("scenarios") {
        e.as_object_mut().expect("entry").remove("fold");
    }
    let old: Manifest = serde_json::from_value(old).expect("old manifest");
    assert!(!old.has_folds() && old.oracle_train().is_none());
    // A scenario's own features assign it to its own domain.
    let e = &a.scenarios[17];
    let r = synthetic_records(1500, 4)
        .into_iter()
        .find(|r| r.id == e.id)
        .expect("record");
    assert_eq!(a.assign(&r.features).0, e.domain);
}

fn transformed_features(angle: f64, shift: (f64, f64)) -> [f64; FEATURE_COUNT] {
    let (c, s) = (angle.cos(), angle.sin());
    let t = |p: Point2| Point2::new(c * p.x - s * p.y + shift.0, s * p.x + c * p.y + shift.1);
    let net = synth::road::generate(synth::Family::FourWay, &mut SplitMix64::new(9));
    let lanes: Vec<RawLane> = net
        .lanes
        .iter()
        .enumerate()
        .map(|(i, l)| RawLane {
            successors: l.successors.iter().map(|&x| x as i64).collect(),
            predecessors: l.predecessors.iter().map(|&x| x as i64).collect(),
            left_neighbor: l.left.map(|x| x as i64),
            right_neighbor: l.right.map(|x| x as i64),
            is_intersection: l.is_intersection,
            turn_direction: l.turn,
            ..RawLane::new(i as i64, l.points.iter().map(|&p| t(p)).collect())
        })
        .collect();
    let map = LaneMap::new("T", lanes).expect("map");
    // The agent stands 10 m before the end of an approach lane, heading along it.
    let approach = net
        .lanes
        .iter()
        .find(|l| l.successors.len() >= 2)
        .expect("approach lane");
    let n = approach.points.len();
    let (a, b) = (t(approach.points[n - 8]), t(approach.points[n - 7]));
    shift::road_features(&map, a, (b.y - a.y).atan2(b.x - a.x))
}

#[test]
fn features_are_invariant_to_moving_the_whole_scene() {
    let base = transformed_features(0.0, (0.0, 0.0));
    assert!(base.iter().any(|&v| v != 0.0));
    for (angle, shift) in [
        (1.0, (3000.0, -2000.0)),
        (-2.5, (-4800.0, 4900.0)),
        (std::f64::consts::PI, (10.0, 10.0)),
    ] {
        let moved = transformed_features(angle, shift);
        for (k, (x, y)) in base.iter().zip(&moved).enumerate() {
            assert!(
                (x - y).abs() < 1e-6 * (1.0 + x.abs()),
                "feature {} ({}): {x} vs {y}",
                k,
                shift::FEATURES[k].name
            );
        }
    }
}

#[test]
fn unseen_domains_hold_families_rare_in_the_seen_ones() {
    let records = synthetic_records(3000, 2);
    let manifest = Manifest::build(records, &SplitConfig::default()).expect("split");
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    let mut unseen: BTreeMap<String, usize> = BTreeMap::new();
    for e in &manifest.scenarios {
        let family = e.city[..3].to_string();
        *if e.split == Subset::Test {
            &mut unseen
        } else {
            &mut seen
        }
        .entry(family)
        .or_insert(0) += 1;
    }
    let (ns, nu) = (
        seen.values().sum::<usize>() as f64,
        unseen.values().sum::<usize>() as f64,
    );
    let over_represented: Vec<(&String, f64, f64)> = unseen
        .iter()
        .map(|(f, &u)| {
            (
                f,
                u as f64 / nu,
                seen.get(f).copied().unwrap_or(0) as f64 / ns,
            )
        })
        .filter(|(_, u, s)| *u >= 0.2 && *s <= 0.5 * *u)
        .collect();
    assert!(
        !over_represented.is_empty(),
        "no family dominates the unseen domains while rare in the seen ones: seen {seen:?}, unseen {unseen:?}"
    );
}

#[test]
fn place_domains_follow_the_cities() {
    let mut records = synthetic_records(600, 2);
    for (i, r) in records.iter_mut().enumerate() {
        r.city = ["MIA", "PIT", "ATX"][i % 3].to_string();
    }
    let config = SplitConfig {
        domains: 3,
        unseen: vec![1],
        domains_by: shift::DomainsBy::City,
        ..SplitConfig::default()
    };
    let m = Manifest::build(records.clone(), &config).expect("split");
    assert_eq!(m.domain_names, ["ATX", "MIA", "PIT"]);
    for e in &m.scenarios {
        assert_eq!(m.domain_names[e.domain], e.city);
        assert_eq!(e.split == Subset::Test, e.city == "MIA", "{}", e.id);
    }
    let r = &records[0]; // MIA
    assert_eq!(m.assign_record(r).map(|a| a.0), Some(1));
    let mut stranger = r.clone();
    stranger.city = "WDC".into();
    assert_eq!(m.assign_record(&stranger), None);
    assert_eq!(m.domain_label(2), "2 PIT");
    // The number of domains must be the number of places.
    let wrong = SplitConfig {
        domains: 4,
        ..config
    };
    assert!(Manifest::build(records, &wrong).is_err());
}
