//! K-Means with k-means++ initialisation and restarts (the best inertia wins),
//! seeded; assignments in parallel.

use common::SplitMix64;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// A fitted clustering.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KMeans {
    /// Cluster centres.
    pub centers: Vec<Vec<f64>>,
    /// Sum of squared distances to the assigned centre.
    pub inertia: f64,
}

fn dist2(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// Index of the nearest centre (first on ties).
pub fn nearest(centers: &[Vec<f64>], x: &[f64]) -> usize {
    let mut best = (f64::INFINITY, 0);
    for (i, c) in centers.iter().enumerate() {
        let d = dist2(c, x);
        if d < best.0 {
            best = (d, i);
        }
    }
    best.1
}

fn plus_plus(points: &[Vec<f64>], k: usize, rng: &mut SplitMix64) -> Vec<Vec<f64>> {
    let mut centers = vec![points[rng.range(0, points.len() - 1)].clone()];
    let mut d: Vec<f64> = points.iter().map(|p| dist2(p, &centers[0])).collect();
    while centers.len() < k {
        let total: f64 = d.iter().sum();
        let next = if total <= 0.0 {
            rng.range(0, points.len() - 1)
        } else {
            let mut target = rng.unit() * total;
            let mut idx = points.len() - 1;
            for (i, &w) in d.iter().enumerate() {
                if target < w {
                    idx = i;
                    break;
                }
                target -= w;
            }
            idx
        };
        centers.push(points[next].clone());
        let c = &centers[centers.len() - 1];
        for (di, p) in d.iter_mut().zip(points) {
            *di = di.min(dist2(p, c));
        }
    }
    centers
}

fn lloyd(points: &[Vec<f64>], mut centers: Vec<Vec<f64>>, max_iter: usize) -> KMeans {
    let dim = points[0].len();
    for _ in 0..max_iter {
        let labels: Vec<usize> = points.par_iter().map(|p| nearest(&centers, p)).collect();
        let mut sums = vec![vec![0.0; dim]; centers.len()];
        let mut counts = vec![0usize; centers.len()];
        for (p, &l) in points.iter().zip(&labels) {
            counts[l] += 1;
            for (s, x) in sums[l].iter_mut().zip(p) {
                *s += x;
            }
        }
        let mut moved = 0.0;
        for (c, (s, &n)) in centers.iter_mut().zip(sums.iter().zip(&counts)) {
            if n > 0 {
                let new: Vec<f64> = s.iter().map(|x| x / n as f64).collect();
                moved += dist2(c, &new);
                *c = new;
            }
        }
        if moved < 1e-18 {
            break;
        }
    }
    // Sequential sum: a parallel float reduction could change with the thread schedule.
    let inertia = points
        .iter()
        .map(|p| dist2(p, &centers[nearest(&centers, p)]))
        .sum();
    KMeans { centers, inertia }
}

/// Fits `k` clusters with `restarts` k-means++ starts (at least one), keeping the
/// lowest inertia (first on ties).
pub fn fit(points: &[Vec<f64>], k: usize, restarts: usize, seed: u64) -> KMeans {
    let mut rng = SplitMix64::new(seed);
    let k = k.min(points.len()).max(1);
    let mut best: Option<KMeans> = None;
    for _ in 0..restarts.max(1) {
        let init = plus_plus(points, k, &mut rng);
        let run = lloyd(points, init, 300);
        if best.as_ref().is_none_or(|b| run.inertia < b.inertia) {
            best = Some(run);
        }
    }
    best.unwrap_or(KMeans {
        centers: Vec::new(),
        inertia: 0.0,
    })
}
