//! NN+map: exact nearest neighbours over the training histories (sum of squared
//! distances over the observed steps, in the sample frame); the prediction is the
//! futures of the `k` nearest, nearest first (ties: lower index).

use rayon::prelude::*;

use crate::data::TrajectorySet;

/// The training set, ready for queries.
#[derive(Clone, Debug)]
pub struct NearestNeighbours {
    set: TrajectorySet,
}

/// Training samples per parallel chunk of the search.
const CHUNK: usize = 4096;

impl NearestNeighbours {
    /// Indexes a training set ("training" NN+map is building this index).
    pub fn new(set: TrajectorySet) -> Self {
        Self { set }
    }

    /// The indexed set.
    pub fn set(&self) -> &TrajectorySet {
        &self.set
    }

    /// The `k` nearest training samples to `history` (`[obs * 2]`): `(index,
    /// squared distance)`, nearest first, ties by index. Exact.
    pub fn query(&self, history: &[f32], k: usize) -> Vec<(usize, f32)> {
        let d = self.set.obs * 2;
        let n = self.set.len();
        if history.len() != d || k == 0 || n == 0 {
            return Vec::new();
        }
        let chunks: Vec<Vec<(usize, f32)>> = (0..n.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut best: Vec<(usize, f32)> = Vec::with_capacity(k + 1);
                for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                    let row = self.set.history(i);
                    let dist: f32 = row
                        .iter()
                        .zip(history)
                        .map(|(a, b)| (a - b) * (a - b))
                        .sum();
                    insert(&mut best, (i, dist), k);
                }
                best
            })
            .collect();
        let mut best = Vec::with_capacity(k + 1);
        for c in chunks {
            for item in c {
                insert(&mut best, item, k);
            }
        }
        best
    }

    /// Futures (`[pred * 2]` each) of the `k` nearest neighbours of `history`.
    pub fn predict(&self, history: &[f32], k: usize) -> Vec<Vec<f32>> {
        self.query(history, k)
            .into_iter()
            .map(|(i, _)| self.set.future(i).to_vec())
            .collect()
    }
}

/// Keeps `best` sorted by (distance, index) with at most `k` entries.
fn insert(best: &mut Vec<(usize, f32)>, item: (usize, f32), k: usize) {
    let pos = best.partition_point(|&(i, d)| d < item.1 || (d == item.1 && i < item.0));
    if pos < k {
        best.insert(pos, item);
        best.truncate(k);
    }
}
