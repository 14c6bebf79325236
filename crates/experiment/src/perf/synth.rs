//! `bench synth`: generating the synthetic benchmark in memory, with its
//! realism layer against the clean generator in the same run.

use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

/// One generator's figures.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct SynthRate {
    /// Scenarios generated.
    pub scenarios: usize,
    /// Networks simulated.
    pub networks: usize,
    /// CSV bytes produced.
    pub bytes: usize,
    /// Wall time, seconds.
    pub seconds: f64,
    /// Scenarios per second.
    pub scenarios_per_s: f64,
}

/// The figures of one `bench synth` run.
#[derive(Clone, Debug, Serialize)]
pub struct SynthBenchReport {
    /// Worker threads.
    pub threads: usize,
    /// The default generator (realism layer on).
    pub realistic: SynthRate,
    /// The clean generator (`--clean`), the baseline.
    pub clean: SynthRate,
}

fn rate(config: &synth::SynthConfig, scenarios: usize) -> SynthRate {
    let start = Instant::now();
    let (mut made, mut bytes, mut next) = (0usize, 0usize, 0usize);
    while made < scenarios {
        let batch: Vec<(usize, usize)> = (next..next + 16)
            .into_par_iter()
            .map(|k| {
                let net = synth::network(k, config);
                (
                    net.scenarios.len(),
                    net.scenarios.iter().map(|s| s.0.len()).sum::<usize>() + net.map_xml.len(),
                )
            })
            .collect();
        next += 16;
        for (n, b) in batch {
            made += n;
            bytes += b;
        }
    }
    let seconds = start.elapsed().as_secs_f64();
    SynthRate {
        scenarios: made,
        networks: next,
        bytes,
        seconds,
        scenarios_per_s: made as f64 / seconds.max(1e-9),
    }
}

/// Generates at least `scenarios` scenarios (seed `seed`) in memory with the
/// default and with the clean generator (CSV and map text built, nothing written).
pub fn bench_synth(scenarios: usize, seed: u64) -> SynthBenchReport {
    let config = |realism| synth::SynthConfig {
        seed,
        realism,
        ..synth::SynthConfig::default()
    };
    let realistic = rate(&config(synth::Realism::default()), scenarios);
    let clean = rate(&config(synth::Realism::clean()), scenarios);
    SynthBenchReport {
        threads: rayon::current_num_threads(),
        realistic,
        clean,
    }
}

impl std::fmt::Display for SynthBenchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "synthetic benchmark generation in memory, {} threads",
            self.threads
        )?;
        for (name, r) in [
            ("realistic (default)", self.realistic),
            ("clean (--clean)", self.clean),
        ] {
            writeln!(
                f,
                "  {name:<20} {:>6} scenarios from {:>4} networks in {:>6.2} s: {:>6.0} scenarios/s, {:.1} KB per scenario",
                r.scenarios,
                r.networks,
                r.seconds,
                r.scenarios_per_s,
                r.bytes as f64 / r.scenarios.max(1) as f64 / 1000.0
            )?;
        }
        writeln!(
            f,
            "  realism layer costs {:.2}x the clean generator's time per scenario",
            self.clean.scenarios_per_s / self.realistic.scenarios_per_s.max(1e-9)
        )
    }
}
