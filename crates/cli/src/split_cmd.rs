//! `frenetshift split` (build or apply the domain split) and `frenetshift bench split`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use rayon::prelude::*;
use shift::{FEATURES, Manifest, Record, SplitConfig};

use crate::scan::DatasetArgs;
use common::write_atomic;
use experiment::dataset::{collect_records, write_bench};

/// Arguments of `frenetshift split`.
#[derive(Debug, Args)]
pub struct SplitArgs {
    #[command(flatten)]
    dataset: DatasetArgs,
    /// Output folder (`manifest.json`, `table1.md`, `table1.csv`, `domains.png`,
    /// `overlap.png`, `city_mix.csv`); with `--assign`, `assigned.json`.
    #[arg(long)]
    out: PathBuf,
    /// Seed of K-Means and of the train/val shuffle.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Number of domains.
    #[arg(long, default_value_t = 10)]
    domains: usize,
    /// Unseen (test) domains, comma separated.
    #[arg(long, value_delimiter = ',', default_value = "7,8,9")]
    unseen: Vec<usize>,
    /// K-Means restarts.
    #[arg(long, default_value_t = 10)]
    restarts: usize,
    /// Assign the dataset's scenarios to the domains of an existing manifest instead.
    #[arg(long)]
    assign: Option<PathBuf>,
}

/// A file that failed to load: (file, reason).

/// Runs `split`. Exit status 0; failed files are reported and left out.
pub fn run(args: &SplitArgs) -> Result<()> {
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let start = Instant::now();
    let (kind, read) = args.dataset.open()?;
    let (records, failures) = collect_records(&args.dataset.data, kind, &read)?;
    let read_s = start.elapsed().as_secs_f64();
    if !failures.is_empty() {
        eprintln!(
            "{} file(s) failed to load and are left out:",
            failures.len()
        );
        for (f, e) in &failures {
            eprintln!("  {f}: {e}");
        }
    }
    if let Some(manifest_path) = &args.assign {
        let text = std::fs::read_to_string(manifest_path)
            .with_context(|| format!("reading {}", manifest_path.display()))?;
        let manifest: Manifest = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a manifest", manifest_path.display()))?;
        let mut assigned: Vec<serde_json::Value> = records
            .iter()
            .map(|r| {
                let (domain, pc) = manifest.assign(&r.features);
                serde_json::json!({"id": r.id, "file": r.file, "domain": domain, "seen": !manifest.config.unseen.contains(&domain), "pc": pc})
            })
            .collect();
        assigned.sort_by(|a, b| a["id"].as_str().cmp(&b["id"].as_str()));
        let out = args.out.join("assigned.json");
        write_atomic(&out, serde_json::to_string_pretty(&serde_json::json!({"manifest": manifest_path.display().to_string(), "scenarios": assigned}))?.as_bytes())?;
        println!(
            "{} scenarios assigned to the domains of {} -> {}",
            records.len(),
            manifest_path.display(),
            out.display()
        );
        return Ok(());
    }
    let config = SplitConfig {
        seed: args.seed,
        domains: args.domains,
        unseen: args.unseen.clone(),
        restarts: args.restarts,
        ..SplitConfig::default()
    };
    let (manifest, fit_s) = write_bench(records, &config, &args.out)?;
    println!(
        "{} scenarios from {} -> {} ({:.2} s reading + {} features, {:.2} s standardize + PCA + K-Means)",
        manifest.scenarios.len(),
        args.dataset.data.display(),
        args.out.display(),
        read_s,
        FEATURES.len(),
        fit_s
    );
    println!(
        "PCA explained variance: {:.1}% + {:.1}%; silhouette {:.3}",
        100.0 * manifest.pca.explained_ratio.first().copied().unwrap_or(0.0),
        100.0 * manifest.pca.explained_ratio.get(1).copied().unwrap_or(0.0),
        manifest.silhouette
    );
    print!("{}", report::tables::table1_markdown(&manifest));
    Ok(())
}

/// Arguments of `frenetshift bench split`.
#[derive(Debug, Args)]
pub struct SplitBenchArgs {
    /// Scenarios to split (distinct synthetic scenes, cycled).
    #[arg(long, default_value_t = 245_000)]
    scenarios: usize,
    /// Distinct synthetic scenarios generated in memory.
    #[arg(long, default_value_t = 3000)]
    distinct: usize,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

/// Runs `bench split`: features + standardize + PCA + K-Means on `--scenarios`
/// scenarios held in memory.
pub fn run_bench(args: &SplitBenchArgs) -> Result<()> {
    let config = synth::SynthConfig {
        seed: args.seed,
        ..synth::SynthConfig::default()
    };
    // Distinct scenes in memory, read back through the Argoverse 1 parsers.
    let mut scenarios = Vec::new();
    let mut k = 0;
    while scenarios.len() < args.distinct.max(1) {
        let batch: Vec<synth::NetworkOutput> = (k..k + 16)
            .into_par_iter()
            .map(|i| synth::network(i, &config))
            .collect();
        k += 16;
        for net in batch {
            let path = PathBuf::from(&net.map_file);
            let map = std::sync::Arc::new(scene::av1::parse_map(&path, &net.map_xml, &net.city)?);
            for (j, csv) in net.scenarios.iter().enumerate() {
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
    scenarios.truncate(args.distinct.max(1));
    let n = args.scenarios.max(10);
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
    let report = serde_json::json!({
        "scenarios": n,
        "distinct_scenarios": scenarios.len(),
        "threads": rayon::current_num_threads(),
        "features_s": features_s,
        "pca_kmeans_s": fit_s,
        "total_s": features_s + fit_s,
        "features_per_s": n as f64 / features_s,
        "silhouette": manifest.silhouette,
    });
    if args.json {
        println!("{report}");
    } else {
        println!(
            "shift split on {n} scenarios ({} distinct synthetic scenes, cycled), {} threads",
            scenarios.len(),
            rayon::current_num_threads()
        );
        println!(
            "  21 features              {features_s:>7.2} s ({:.0} scenarios/s)",
            n as f64 / features_s
        );
        println!("  standardize + PCA + K-Means (k = 10, 10 restarts) {fit_s:>7.2} s");
        println!(
            "  total                    {:>7.2} s   target < 30 s",
            features_s + fit_s
        );
    }
    Ok(())
}
