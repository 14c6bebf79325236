//! `bench nn`: NN+map exact search against a large training set.

use std::hint::black_box;
use std::time::Instant;

use common::SplitMix64;
use serde::Serialize;

/// The figures of one `bench nn` run.
#[derive(Clone, Debug, Serialize)]
pub struct NnBenchReport {
    /// Training samples searched.
    pub train: usize,
    /// Queries timed.
    pub queries: usize,
    /// Wall time per query, seconds.
    pub seconds_per_query: f64,
    /// Worker threads.
    pub threads: usize,
}

/// The report as `frenetshift bench nn` prints it.
impl std::fmt::Display for NnBenchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "NN+map exact search over {} training samples: {:.2} ms per query ({:.0} queries/s, {} threads)",
            self.train,
            1000.0 * self.seconds_per_query,
            1.0 / self.seconds_per_query,
            self.threads
        )
    }
}

/// Times NN+map's exact search: `queries` random queries against `train` random
/// training histories (20 observed steps), returning seconds per query.
pub fn bench_nn(train: usize, queries: usize) -> NnBenchReport {
    let mut rng = SplitMix64::new(1);
    let (obs, pred) = (20, 30);
    let mut set = models::data::TrajectorySet {
        obs,
        pred,
        histories: Vec::with_capacity(train * obs * 2),
        futures: vec![0.0; train * pred * 2],
        ids: (0..train).map(|i| i.to_string()).collect(),
    };
    for _ in 0..train * obs * 2 {
        set.histories.push(rng.uniform(-30.0, 30.0) as f32);
    }
    let nn = models::nearest::NearestNeighbours::new(set);
    let queries: Vec<Vec<f32>> = (0..queries.max(1))
        .map(|_| {
            (0..obs * 2)
                .map(|_| rng.uniform(-30.0, 30.0) as f32)
                .collect()
        })
        .collect();
    let t = Instant::now();
    let mut checksum = 0usize;
    for q in &queries {
        checksum += nn.query(q, 6).first().map_or(0, |x| x.0);
    }
    let secs = t.elapsed().as_secs_f64();
    black_box(checksum);
    NnBenchReport {
        train,
        queries: queries.len(),
        seconds_per_query: secs / queries.len() as f64,
        threads: rayon::current_num_threads(),
    }
}
