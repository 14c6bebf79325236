//! From a dataset folder to a shift benchmark: features of every scenario, the
//! split, and its files (manifest, Table I, domain figures).

use std::path::Path;
use std::sync::Mutex;
use std::time::Instant;

use scene::DatasetKind;
use scene::dataset::{self, ReadOptions};
use shift::{Manifest, Record, SplitConfig};

use crate::{Result, create_dir, write_file, write_json};

/// A file that failed to load, and why.
pub type Failed = (String, String);

/// The shift record (21 features) of every scenario in `dir`, read in parallel
/// with a progress bar, and every file that failed (never a silent drop).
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
    let failures = dataset::for_each_file(&files, kind, read, true, |file, scenarios| {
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
    let failures = failures
        .into_iter()
        .map(|f| (f.file.display().to_string(), f.error.to_string()))
        .collect();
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
    let points: Vec<([f64; 2], usize)> = manifest
        .scenarios
        .iter()
        .map(|e| (e.pc, e.domain))
        .collect();
    report::plot_domains(&points, &manifest.centers, &out.join("domains.png"), 50_000)?;
    report::plot_overlap(
        &points,
        manifest.centers.len(),
        &out.join("overlap.png"),
        3_000,
    )?;
    Ok((manifest, fit_s))
}
