//! `bench split`: features + PCA + K-Means of the shift split in memory.

use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;
use shift::{Manifest, Record, SplitConfig};

use crate::Result;

/// The figures of one `bench split` run.
#[derive(Clone, Debug, Serialize)]
pub struct SplitBenchReport {
    /// Records split.
    pub scenarios: usize,
    /// Distinct scenes cycled.
    pub distinct_scenarios: usize,
    /// Worker threads.
    pub threads: usize,
    /// Computing the 21 features, seconds.
    pub features_s: f64,
    /// Standardize + PCA + K-Means, seconds.
    pub pca_kmeans_s: f64,
    /// Both, seconds.
    pub total_s: f64,
    /// Feature throughput, scenarios per second.
    pub features_per_s: f64,
    /// Silhouette of the fitted split.
    pub silhouette: f64,
}

/// Features + PCA + K-Means on `scenarios` records in memory, cycling `distinct`
/// synthetic scenes (seed `seed`) read back through the Argoverse 1 parsers.
///
/// # Errors
/// A generated scene fails to parse, or the split cannot be fitted.
pub fn bench_split(scenarios_n: usize, distinct: usize, seed: u64) -> Result<SplitBenchReport> {
    let config = synth::SynthConfig {
        seed,
        ..synth::SynthConfig::default()
    };
    // Distinct scenes in memory, read back through the Argoverse 1 parsers.
    let mut scenarios = Vec::new();
    let mut k = 0;
    while scenarios.len() < distinct.max(1) {
        let batch: Vec<synth::NetworkOutput> = (k..k + 16)
            .into_par_iter()
            .map(|i| synth::network(i, &config))
            .collect();
        k += 16;
        for net in batch {
            let path = PathBuf::from(&net.map_file);
            let map = std::sync::Arc::new(scene::av1::parse_map(&path, &net.map_xml, &net.city)?);
            for (j, (csv, _)) in net.scenarios.iter().enumerate() {
                let mut s = scene::av1::parse_scenario(
                    Path::new(&format!("{}_{j}.csv", net.city)),
                    csv.as_bytes(),
                    None,
                )?;
                s.map = Some(map.clone());
                scenarios.push(s);
            }
        }
    }
    scenarios.truncate(distinct.max(1));
    let n = scenarios_n.max(10);
    let t0 = Instant::now();
    let records: Vec<Record> = (0..n)
        .into_par_iter()
        .map(|i| {
            let s = &scenarios[i % scenarios.len()];
            Record {
                id: format!("{i:07}"),
                file: String::new(),
                city: s.city.clone(),
                features: shift::features(s),
            }
        })
        .collect();
    let features_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let manifest = Manifest::build(records, &SplitConfig::default())?;
    let fit_s = t1.elapsed().as_secs_f64();
    Ok(SplitBenchReport {
        scenarios: n,
        distinct_scenarios: scenarios.len(),
        threads: rayon::current_num_threads(),
        features_s,
        pca_kmeans_s: fit_s,
        total_s: features_s + fit_s,
        features_per_s: n as f64 / features_s,
        silhouette: manifest.silhouette,
    })
}

/// The report as `frenetshift bench` prints it.
impl std::fmt::Display for SplitBenchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let r = self;
        let n = r.scenarios;
        let (features_s, fit_s) = (r.features_s, r.pca_kmeans_s);
        writeln!(
            f,
            "shift split on {n} scenarios ({} distinct synthetic scenes, cycled), {} threads",
            r.distinct_scenarios, r.threads
        )?;
        writeln!(
            f,
            "  21 features              {features_s:>7.2} s ({:.0} scenarios/s)",
            n as f64 / features_s
        )?;
        writeln!(
            f,
            "  standardize + PCA + K-Means (k = 10, 10 restarts) {fit_s:>7.2} s"
        )?;
        writeln!(
            f,
            "  total                    {:>7.2} s   target < 30 s",
            features_s + fit_s
        )?;
        Ok(())
    }
}
