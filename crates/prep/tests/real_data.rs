//! Normalize → denormalize on the real Argoverse 2 and CommonRoad samples: the
//! ground-truth future comes back within 1e-4 m on average (the paper's claim);
//! and the cache writes, reads back and resumes.

use prep::cache::{Cache, config_key, preprocess};
use prep::{Frame, NormalizerConfig, SampleTransform, normalize};
use scene::DatasetKind;
use scene::dataset::{self, ReadOptions};

mod support;
use support::shared_data as data_dir;

fn scenarios(sub: &str, kind: DatasetKind) -> Vec<scene::Scenario> {
    let Some(dir) = data_dir(sub) else {
        return Vec::new();
    };
    let files = dataset::list_files(&dir, kind).expect("list");
    files
        .iter()
        .flat_map(|f| dataset::read_file(f, kind, &ReadOptions::default()).expect("read"))
        .collect()
}

#[test]
fn round_trip_of_the_future_on_real_scenes() {
    for (sub, kind) in [
        ("argoverse2", DatasetKind::Av2),
        ("commonroad", DatasetKind::CommonRoad),
    ] {
        let all = scenarios(sub, kind);
        for frame in [Frame::Frenet, Frame::Cartesian] {
            let config = NormalizerConfig {
                frame,
                ..Default::default()
            };
            let (mut sum, mut max, mut n, mut fallbacks) = (0.0, 0.0_f64, 0usize, 0usize);
            for s in all.iter().filter(|s| s.has_future()) {
                let sample = normalize(s, &config).expect("normalize");
                if matches!(
                    sample.transform,
                    SampleTransform::Frenet { fallback: true, .. }
                ) {
                    fallbacks += 1;
                }
                let future = sample.focal_future.clone().expect("future");
                let back = sample.denormalize(&[future]).expect("denormalize");
                for (k, p) in back[0].iter().enumerate() {
                    let truth = s
                        .focal_track()
                        .position(s.obs_steps + k)
                        .expect("future position");
                    let e = p.distance(truth);
                    sum += e;
                    max = max.max(e);
                    n += 1;
                }
            }
            if n == 0 {
                continue;
            }
            let mean = sum / n as f64;
            eprintln!(
                "{sub} {frame:?}: {n} future points, round trip mean {mean:.3e} m, max {max:.3e} m, {fallbacks} fallbacks"
            );
            assert!(mean < 1e-4, "{sub} {frame:?}: mean {mean}");
            assert!(max < 1e-3, "{sub} {frame:?}: max {max}");
            if frame == Frame::Frenet {
                assert_eq!(
                    fallbacks, 0,
                    "{sub}: every real scene has lanes near the agent"
                );
            }
        }
    }
}

#[test]
fn cache_writes_reads_and_resumes() {
    let Some(dir) = data_dir("argoverse2") else {
        return;
    };
    let files = dataset::list_files(&dir, DatasetKind::Av2).expect("list");
    let tmp = tempfile::tempdir().expect("tempdir");
    let config = NormalizerConfig::default();
    let cache = Cache::open(tmp.path(), &config).expect("open");
    assert!(cache.dir().ends_with(config_key(&config)));
    let run = || {
        preprocess(
            &files,
            DatasetKind::Av2,
            &ReadOptions::default(),
            &config,
            &cache,
            false,
        )
    };
    let first = run();
    assert_eq!((first.written, first.files_skipped), (3, 0));
    assert!(first.failures.is_empty(), "{:?}", first.failures);
    let again = run();
    assert_eq!(
        (again.written, again.files_skipped),
        (0, 3),
        "finished files are skipped"
    );
    let s = dataset::read_file(&files[0], DatasetKind::Av2, &ReadOptions::default()).expect("read");
    let stored = cache.read(&s[0].id).expect("read back");
    assert_eq!(stored, normalize(&s[0], &config).expect("normalize"));
    // A corrupted sample (same length) fails its checksum, naming the file.
    let path = cache.sample_path(&s[0].id);
    let mut bytes = std::fs::read(&path).expect("sample");
    bytes[10] ^= 0x40;
    std::fs::write(&path, &bytes).expect("corrupt");
    let err = cache.read(&s[0].id).expect_err("corrupt").to_string();
    assert!(err.contains("checksum") && err.contains(".sample"), "{err}");
    // A truncated sample makes its file undone: the next run recomputes it.
    std::fs::write(&path, &bytes[..bytes.len() / 2]).expect("truncate");
    let fixed = run();
    assert_eq!(
        (fixed.written, fixed.files_skipped),
        (1, 2),
        "only the stale file"
    );
    assert_eq!(cache.read(&s[0].id).expect("recomputed"), stored);
    // A source whose size or modification time changed since it was read is
    // recomputed (here: the same bytes, touched), the others are not.
    let copy = tmp.path().join("copy");
    std::fs::create_dir_all(&copy).expect("mkdir");
    // Each scenario folder copied whole (the parquet beside its map).
    let copies: Vec<std::path::PathBuf> = files
        .iter()
        .map(|f| {
            let from = f.parent().expect("folder");
            let to = copy.join(from.file_name().expect("name"));
            std::fs::create_dir_all(&to).expect("mkdir");
            for entry in std::fs::read_dir(from).expect("list") {
                let p = entry.expect("entry").path();
                std::fs::copy(&p, to.join(p.file_name().expect("name"))).expect("copy");
            }
            to.join(f.file_name().expect("name"))
        })
        .collect();
    let copy_cache = Cache::open(&tmp.path().join("copy-cache"), &config).expect("open");
    let run_copies = || {
        preprocess(
            &copies,
            DatasetKind::Av2,
            &ReadOptions::default(),
            &config,
            &copy_cache,
            false,
        )
    };
    assert_eq!(run_copies().written, 3);
    let touched = std::time::SystemTime::now() + std::time::Duration::from_secs(5);
    std::fs::File::options()
        .write(true)
        .open(&copies[1])
        .and_then(|f| f.set_modified(touched))
        .expect("touch");
    let after = run_copies();
    assert_eq!(
        (after.written, after.files_skipped),
        (1, 2),
        "only the touched file"
    );
    // Markers written before the source's stamp was recorded (no `.source`
    // beside them) still count as done when the file is not newer.
    for entry in std::fs::read_dir(copy_cache.dir().join("done")).expect("done") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "source") {
            std::fs::remove_file(path).expect("remove stamp");
        }
    }
    std::fs::File::options()
        .write(true)
        .open(&copies[1])
        .and_then(|f| f.set_modified(std::time::UNIX_EPOCH + std::time::Duration::from_secs(1)))
        .expect("backdate");
    assert_eq!(run_copies().files_skipped, 3, "old markers resume");
    // A different config gets its own folder.
    let other = NormalizerConfig {
        frame: Frame::Cartesian,
        ..Default::default()
    };
    assert_ne!(config_key(&other), config_key(&config));
    let other_cache = Cache::open(tmp.path(), &other).expect("open");
    assert!(
        other_cache.read(&s[0].id).is_err(),
        "no stale sample from another config"
    );
}

#[test]
fn samples_carry_their_lanes_topology() {
    for (sub, kind) in [
        ("argoverse2", DatasetKind::Av2),
        ("commonroad", DatasetKind::CommonRoad),
    ] {
        let all = scenarios(sub, kind);
        let (mut links, mut sides, mut lanes) = (0usize, 0usize, 0usize);
        for s in &all {
            let sample = normalize(s, &NormalizerConfig::default()).expect("normalize");
            sample.check().expect("consistent");
            let a = &sample.lane_attributes;
            lanes += a.len();
            for (i, lane) in a.iter().enumerate() {
                // A successor link is seen from both ends.
                for &j in &lane.successors {
                    assert!(
                        a[j as usize].predecessors.contains(&(i as u32)),
                        "{sub} {}: lane {} → {} but not back",
                        sample.scenario_id,
                        lane.lane_id,
                        a[j as usize].lane_id
                    );
                    links += 1;
                }
                sides += usize::from(lane.left.is_some()) + usize::from(lane.right.is_some());
                assert!(lane.left != Some(i as u32) && lane.right != Some(i as u32));
            }
        }
        eprintln!("{sub}: {lanes} lanes, {links} successor links, {sides} side neighbours");
        if !all.is_empty() {
            assert!(links > 0, "{sub}: no lane links in any sample");
        }
    }
}
