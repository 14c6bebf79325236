//! From a dataset folder to a shift benchmark: features of every scenario, the
//! split, and its files (manifest, Table I, domain figures).

use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use scene::DatasetKind;
use scene::dataset::{self, ReadOptions};
use serde::Serialize;
use shift::{Manifest, Record, SplitConfig};

use crate::{ExperimentError, Result, create_dir, write_file, write_json};

/// A file that failed to load, and why.
pub type Failed = (String, String);

/// The shift record (21 features) of every scenario in `dir`, read in parallel
/// with a progress bar, and every file that failed (never a silent drop). A
/// scenario without a lane map has no road features: its file is a failure.
///
/// # Errors
/// The folder cannot be listed.
pub fn collect_records(
    dir: &Path,
    kind: DatasetKind,
    read: &ReadOptions,
) -> Result<(Vec<Record>, Vec<Failed>)> {
    let files = dataset::list_files(dir, kind)?;
    let records = Mutex::new(Vec::new());
    let unmapped = Mutex::new(Vec::new());
    let failures = dataset::for_each_file(&files, kind, read, true, |file, scenarios| {
        if scenarios.iter().any(|s| s.map.is_none())
            && let Ok(mut u) = unmapped.lock()
        {
            u.push((
                file.display().to_string(),
                "no lane map: the road features need one (Argoverse 1: pass --maps or keep map_files beside the data)".to_string(),
            ));
            return;
        }
        let mut out: Vec<Record> = scenarios
            .iter()
            .map(|s| Record {
                id: s.id.clone(),
                file: file.display().to_string(),
                city: s.city.clone(),
                features: shift::features(s),
            })
            .collect();
        if let Ok(mut r) = records.lock() {
            r.append(&mut out);
        }
    });
    let mut failures: Vec<Failed> = failures
        .into_iter()
        .map(|f| (f.file.display().to_string(), f.error.to_string()))
        .collect();
    failures.extend(unmapped.into_inner().unwrap_or_default());
    failures.sort();
    Ok((records.into_inner().unwrap_or_default(), failures))
}

/// Fits the split on `records` and writes `out/manifest.json`, `table1.md`,
/// `table1.csv`, `city_mix.csv`, `domains.png` and `overlap.png`. Returns the
/// manifest and the fitting time in seconds.
///
/// # Errors
/// Too few records for the split, or a file that cannot be written.
pub fn write_bench(
    records: Vec<Record>,
    config: &SplitConfig,
    out: &Path,
) -> Result<(Manifest, f64)> {
    create_dir(out)?;
    // Absolute file paths: the benchmark works from any working directory (and
    // from the Python bindings), not only the one it was split in.
    let records: Vec<Record> = records
        .into_iter()
        .map(|mut r| {
            if let Ok(abs) = std::path::absolute(&r.file) {
                r.file = abs.display().to_string();
            }
            r
        })
        .collect();
    let fit_start = Instant::now();
    let manifest = Manifest::build(records, config)?;
    let fit_s = fit_start.elapsed().as_secs_f64();
    write_json(&out.join("manifest.json"), &manifest)?;
    write_file(
        &out.join("table1.md"),
        report::tables::table1_markdown(&manifest).as_bytes(),
    )?;
    write_file(
        &out.join("table1.csv"),
        report::tables::table1_csv(&manifest).as_bytes(),
    )?;
    let mut mix = String::from("domain,city_prefix,scenarios\n");
    for ((d, prefix), count) in manifest.city_mix(3) {
        mix += &format!("{d},{prefix},{count}\n");
    }
    write_file(&out.join("city_mix.csv"), mix.as_bytes())?;
    draw_domain_figures(&manifest, out)?;
    Ok((manifest, fit_s))
}

/// Draws the domain scatter (`dir/domains.png`) and the overlap grid
/// (`dir/overlap.png`) of a benchmark's manifest; returns their paths.
///
/// # Errors
/// A figure cannot be written.
pub fn draw_domain_figures(manifest: &Manifest, dir: &Path) -> Result<[std::path::PathBuf; 2]> {
    let points: Vec<([f64; 2], usize)> = manifest
        .scenarios
        .iter()
        .map(|e| (e.pc, e.domain))
        .collect();
    let explained = [
        manifest.pca.explained_ratio.first().copied().unwrap_or(0.0),
        manifest.pca.explained_ratio.get(1).copied().unwrap_or(0.0),
    ];
    let labels = report::DomainLabels {
        explained,
        unseen: &manifest.config.unseen,
    };
    let domains = dir.join("domains.png");
    report::plot_domains(&points, &manifest.centers, &labels, &domains, 50_000)?;
    let overlap = dir.join("overlap.png");
    report::plot_overlap(&points, manifest.centers.len(), &labels, &overlap, 3_000)?;
    Ok([domains, overlap])
}

/// One failed file.
#[derive(Debug, Serialize)]
pub struct Failure {
    /// The file.
    pub file: String,
    /// Why it failed.
    pub error: String,
}

/// What `scan` found.
#[derive(Debug, Serialize)]
pub struct ScanReport {
    /// Dataset folder.
    pub dir: String,
    /// Format read.
    pub format: &'static str,
    /// Data files found.
    pub files: usize,
    /// Scenarios that loaded.
    pub scenarios_ok: usize,
    /// Files that failed (a failed file's scenarios are not counted: for
    /// Argoverse one file is one scenario).
    pub scenarios_failed: usize,
    /// Every failure, sorted by file.
    pub failures: Vec<Failure>,
    /// Files that loaded but hold no scenario (CommonRoad scenes shorter than one window).
    pub files_without_scenarios: Vec<String>,
    /// Tracks over all loaded scenarios.
    pub tracks: usize,
    /// Distinct lane maps loaded.
    pub maps: usize,
    /// Lanes in those maps.
    pub lanes: usize,
    /// Wall time of reading (maps included), seconds.
    pub seconds: f64,
    /// Scenarios loaded per second of wall time.
    pub scenarios_per_s: f64,
}

/// Reads every scenario of `dir` (in parallel, a progress bar when `progress`),
/// never stopping at a bad file: counts, every failure with its file, and
/// throughput. `start` is when reading began (map loading included).
///
/// # Errors
/// The folder cannot be listed.
pub fn scan(
    dir: &Path,
    kind: DatasetKind,
    options: &ReadOptions,
    progress: bool,
    start: Instant,
) -> Result<ScanReport> {
    let files = dataset::list_files(dir, kind)?;
    if files.is_empty() {
        return Err(ExperimentError::Data(format!(
            "{}: no {} data files found ({})",
            dir.display(),
            kind.as_str(),
            match kind {
                DatasetKind::Av1 => "looked for *.csv and data/*.csv",
                DatasetKind::Av2 => "looked for */scenario_*.parquet and scenario_*.parquet",
                DatasetKind::CommonRoad => "looked for *.xml",
                DatasetKind::Interaction =>
                    "looked for vehicle_tracks_*.csv in DIR, DIR/* and DIR/recorded_trackfiles/*",
            }
        )));
    }
    let (ok, tracks, lanes, maps) = (
        AtomicUsize::new(0),
        AtomicUsize::new(0),
        AtomicUsize::new(0),
        AtomicUsize::new(0),
    );
    let empty = Mutex::new(Vec::new());
    let per_file_maps = kind != DatasetKind::Av1;
    let failures =
        dataset::for_each_file(&files, kind, options, progress, |file: &Path, scenarios| {
            if scenarios.is_empty()
                && let Ok(mut e) = empty.lock()
            {
                e.push(file.display().to_string());
            }
            ok.fetch_add(scenarios.len(), Ordering::Relaxed);
            tracks.fetch_add(
                scenarios.iter().map(|s| s.tracks.len()).sum(),
                Ordering::Relaxed,
            );
            if per_file_maps {
                // Scenarios cut from one file share its map: count each map once.
                let mut seen: Vec<&std::sync::Arc<scene::LaneMap>> = Vec::new();
                for m in scenarios.iter().filter_map(|s| s.map.as_ref()) {
                    if !seen.iter().any(|x| std::sync::Arc::ptr_eq(x, m)) {
                        seen.push(m);
                    }
                }
                maps.fetch_add(seen.len(), Ordering::Relaxed);
                lanes.fetch_add(seen.iter().map(|m| m.len()).sum(), Ordering::Relaxed);
            }
        });
    if let Some(m) = &options.maps {
        maps.store(m.len(), Ordering::Relaxed);
        lanes.store(
            m.cities()
                .iter()
                .filter_map(|c| m.get(c))
                .map(|m| m.len())
                .sum(),
            Ordering::Relaxed,
        );
    }
    let seconds = start.elapsed().as_secs_f64();
    let scenarios_ok = ok.into_inner();
    let mut files_without_scenarios = empty.into_inner().unwrap_or_default();
    files_without_scenarios.sort();
    Ok(ScanReport {
        dir: dir.display().to_string(),
        format: kind.as_str(),
        files: files.len(),
        scenarios_ok,
        scenarios_failed: failures.len(),
        failures: failures
            .iter()
            .map(|f| Failure {
                file: f.file.display().to_string(),
                error: f.error.to_string(),
            })
            .collect(),
        files_without_scenarios,
        tracks: tracks.into_inner(),
        maps: maps.into_inner(),
        lanes: lanes.into_inner(),
        seconds,
        scenarios_per_s: scenarios_ok as f64 / seconds.max(1e-9),
    })
}
