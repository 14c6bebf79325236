//! The compact sample form (`prep::codec`): `decode(encode(s))` is `s` bit
//! for bit on real and generated scenes in every frame and on samples that
//! break each repetition it relies on; it is smaller than plain postcard; bad
//! bytes are errors, never a panic.

use std::path::Path;

use prep::codec::{decode, encode};
use prep::{Frame, NormalizerConfig, Sample, SampleTransform, normalize};
use scene::DatasetKind;

mod support;
use support::{interaction_scenes, scenarios, shared_data};

/// Bit-for-bit equality: the plain postcard bytes of both (f32 and f64 as
/// their bits, so −0.0 and 0.0 differ).
fn assert_same(a: &Sample, b: &Sample, what: &str) {
    let pa = postcard::to_stdvec(a).expect("encode");
    let pb = postcard::to_stdvec(b).expect("encode");
    assert!(
        pa == pb,
        "{what}: the decoded sample differs from the encoded one"
    );
}

fn round_trip(s: &Sample, what: &str) -> usize {
    let bytes = encode(s).expect("encode");
    let back = decode(&bytes).unwrap_or_else(|e| panic!("{what}: {e}"));
    assert_same(s, &back, what);
    bytes.len()
}

/// A generated INTERACTION-format release (3 locations, 30 vehicles over 40 s).
fn interaction_release(dir: &Path) -> Vec<scene::Scenario> {
    interaction_scenes(dir, 30)
}

fn samples_of(scenes: &[scene::Scenario]) -> Vec<Sample> {
    let frames = [
        Frame::Frenet,
        Frame::Cartesian,
        Frame::ArgoNt,
        Frame::FrenetShared,
        Frame::FrenetRoutes,
    ];
    frames
        .iter()
        .flat_map(|&frame| {
            let config = NormalizerConfig {
                frame,
                ..NormalizerConfig::default()
            };
            scenes
                .iter()
                .filter_map(move |s| normalize(s, &config).ok())
        })
        .collect()
}

#[test]
fn real_and_generated_samples_round_trip_bit_for_bit_and_shrink() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let mut sets = vec![(
        "INTERACTION-format release".to_string(),
        interaction_release(tmp.path()),
    )];
    for (sub, kind) in [
        ("argoverse2", DatasetKind::Av2),
        ("commonroad", DatasetKind::CommonRoad),
        ("argoverse1", DatasetKind::Av1),
    ] {
        if let Some(dir) = shared_data(sub) {
            sets.push((sub.to_string(), scenarios(&dir, kind)));
        }
    }
    for (name, scenes) in sets {
        let samples = samples_of(&scenes);
        assert!(!samples.is_empty(), "{name}: no samples");
        let (mut compact, mut plain) = (0, 0);
        for s in &samples {
            compact += round_trip(s, &format!("{name} {}", s.scenario_id));
            plain += postcard::to_stdvec(s).expect("encode").len();
        }
        eprintln!(
            "{name}: {} samples, {:.0} bytes each compact, {:.0} plain",
            samples.len(),
            compact as f64 / samples.len() as f64,
            plain as f64 / samples.len() as f64
        );
        assert!(
            compact < plain,
            "{name}: {compact} compact bytes, {plain} plain"
        );
    }
}

/// A real sample with neighbours, lanes and several candidate paths.
fn rich_sample() -> Sample {
    let tmp = tempfile::tempdir().expect("tempdir");
    let scenes = interaction_release(tmp.path());
    let config = NormalizerConfig::default();
    scenes
        .iter()
        .filter_map(|s| normalize(s, &config).ok())
        .find(|s| {
            let paths = match &s.transform {
                SampleTransform::Frenet { paths, .. } => paths.len(),
                SampleTransform::Cartesian { .. } => 0,
            };
            paths >= 2 && !s.neighbour_ids.is_empty() && s.lane_vectors.len() >= 4
        })
        .expect("a sample with neighbours, lanes and two paths")
}

#[test]
fn samples_that_break_each_repetition_round_trip_verbatim() {
    let base = rich_sample();
    let mut cases: Vec<(&str, Sample)> = Vec::new();
    let mut s = base.clone();
    let hidden = s.neighbour_history_mask[0].iter().position(|&m| !m);
    match hidden {
        Some(i) => s.neighbour_history[0][i] = [1.5, -2.0],
        None => {
            s.neighbour_history_mask[0][0] = false;
            s.neighbour_history[0][0] = [0.0, -0.0];
        }
    }
    cases.push(("a masked-out entry that is not (+0, +0)", s));
    let mut s = base.clone();
    s.neighbour_future_mask[0].pop();
    cases.push(("a mask shorter than its values", s));
    let mut s = base.clone();
    s.neighbour_history_mask.pop();
    cases.push(("a neighbour without a mask row", s));
    let mut s = base.clone();
    s.lane_vectors[1][0] += 0.25;
    cases.push(("lane vectors that do not chain", s));
    let mut s = base.clone();
    s.lane_vectors[2][1] = -0.0;
    s.lane_vectors[1][3] = 0.0;
    cases.push(("a chain broken only by the sign of zero", s));
    let mut s = base.clone();
    s.lane_of_vector.swap(0, 3);
    cases.push(("lane indices out of order", s));
    let mut s = base.clone();
    s.lane_of_vector.pop();
    cases.push(("fewer lane indices than vectors", s));
    let mut s = base.clone();
    if let SampleTransform::Frenet { paths, .. } = &mut s.transform {
        paths[1] = paths[0].clone();
        paths.push(Vec::new());
        let longer: Vec<[f64; 2]> = paths[0].iter().chain(&paths[0]).copied().collect();
        paths.push(longer);
    }
    cases.push(("identical, empty and extended paths", s));
    let mut s = base.clone();
    s.transform = SampleTransform::Cartesian {
        origin: [1.0, -0.0],
        heading_rad: 0.5,
    };
    cases.push(("a Cartesian transform", s));
    let mut s = base.clone();
    s.lane_vectors.clear();
    s.lane_of_vector.clear();
    s.neighbour_ids.clear();
    s.neighbour_history.clear();
    s.neighbour_history_mask.clear();
    s.neighbour_future.clear();
    s.neighbour_future_mask.clear();
    cases.push(("no lanes, no neighbours", s));
    for (what, s) in &cases {
        round_trip(s, what);
    }
}

#[test]
fn bad_bytes_are_errors_not_panics() {
    let bytes = encode(&rich_sample()).expect("encode");
    for cut in [0, 1, bytes.len() / 3, bytes.len() / 2, bytes.len() - 1] {
        assert!(
            decode(&bytes[..cut]).is_err(),
            "a sample cut at {cut} bytes decodes"
        );
    }
    // Every single-byte change either fails to decode or decodes to some
    // sample: never a panic.
    for i in (0..bytes.len()).step_by(7) {
        let mut b = bytes.clone();
        b[i] ^= 0xA5;
        let _ = decode(&b);
    }
}
