//! The fixed-seed fuzzing budget CI runs: mutations of every shared real file,
//! read by every reader. No panic, no hang, every error names its file.

use scene::fuzz::Target;

#[test]
fn mutated_real_files_fail_cleanly() {
    let data = common::manifest_dir(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    if !data.is_dir() {
        eprintln!("skipped: {} is absent", data.display());
        return;
    }
    let mut seeds = scene::fuzz::seeds(&data);
    assert!(seeds.len() >= 30, "seed files found: {}", seeds.len());
    let work = tempfile::tempdir().expect("tempdir");
    seeds.extend(scene::fuzz::generated_interaction_seeds(work.path()).expect("INTERACTION seeds"));
    for target in [
        Target::Lanelet2,
        Target::InteractionTracks,
        Target::InteractionCases,
    ] {
        assert!(seeds.iter().any(|s| s.target == target), "{target:?}");
    }
    let r = scene::fuzz::run(&seeds, 8_000, 1, work.path());
    assert_eq!(r.cases, 8_000);
    assert!(
        r.clean(),
        "panics {:#?}\nunnamed {:#?}\nslow {:#?}",
        r.panics,
        r.unnamed,
        r.slow
    );
    assert!(r.rejected > 1_000, "most mutations are rejected: {r:?}");
}
