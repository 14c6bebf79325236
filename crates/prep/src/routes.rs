//! Route choice for the [`Frame::FrenetRoutes`] frame: the scene along each
//! candidate route ([`views`]), the route the whole track follows (the training
//! label, [`oracle_route`]), features of each route read off the observed
//! history only ([`features`]), a small multinomial classifier over them
//! ([`RouteClassifier`]), and how K modes are shared over routes by its
//! probabilities ([`allocate_modes`]).
//!
//! A routes sample is the Frenét+ sample along the best path (bit for bit, see
//! the tests) whose transform holds the top P lane candidates and, last, the
//! straight path along the focal heading: the **Cartesian candidate**, the
//! agent-centric frame written in the same `(s − s₁, d)` convention as the lane
//! routes, so one model reads every route's view alike. A sample with no
//! usable lane is the straight path alone (Frenét+'s fallback): one route.
//!
//! The label ([`oracle_route`]) reads the future and exists only for training:
//! the lane candidate that S1 + S2 rank first on the whole focal track, or the
//! Cartesian candidate when the future's last point lies more than
//! [`LEAVE_DISTANCE_M`] from it (no kept lane explains the motion).

use frenet::{Point2, ReferencePath};
use serde::{Deserialize, Serialize};

use crate::PrepError;
use crate::diagnose::{LEAVE_DISTANCE_M, kinematic_endpoint};
use crate::frame::Frame;
use crate::normalize::{Sample, SampleTransform};
use crate::select::{TIE_RELATIVE, score};

/// Values per route in [`features`]: 9 for a lane route, 4 for the Cartesian
/// candidate, each route's vector zero in the other's part.
pub const FEATURES: usize = 13;
/// Sampling interval the kinematic features assume, seconds (every supported
/// dataset records at 10 Hz).
pub const STEP_S: f64 = 0.1;
/// Distances in the features are clipped to this, metres.
const CLIP_M: f64 = 30.0;

/// How many routes a sample offers and which one is the Cartesian candidate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RouteSet {
    /// Routes: lane candidates, then the Cartesian candidate if any.
    pub count: usize,
    /// Lane candidates (the first `lanes` routes).
    pub lanes: usize,
    /// Index of the Cartesian candidate (`None` for a fallback sample, whose
    /// only route is the straight path).
    pub cartesian: Option<usize>,
}

/// The routes of `sample`.
///
/// # Errors
/// A sample that is not a [`Frame::FrenetRoutes`] sample.
pub fn route_set(sample: &Sample) -> Result<RouteSet, PrepError> {
    match (&sample.transform, sample.frame) {
        (
            SampleTransform::Frenet {
                paths, fallback, ..
            },
            Frame::FrenetRoutes,
        ) if !paths.is_empty() => Ok(if *fallback {
            RouteSet {
                count: paths.len(),
                lanes: 0,
                cartesian: None,
            }
        } else {
            RouteSet {
                count: paths.len(),
                lanes: paths.len() - 1,
                cartesian: Some(paths.len() - 1),
            }
        }),
        _ => Err(PrepError::Config {
            field: "frame",
            why: format!(
                "sample {} is in frame {}, route choice needs {}",
                sample.scenario_id,
                sample.frame.as_str(),
                Frame::FrenetRoutes.as_str()
            ),
        }),
    }
}

/// The scene along every route, in route order: view `k` is
/// [`Sample::reframed`]`(k)` holding route `k` alone, so that a predictor
/// which spreads its modes over a sample's paths keeps them on this route
/// (view 0 is the sample itself with its other routes left out).
///
/// # Errors
/// Not a routes sample, or a point the frames cannot take.
pub fn views(sample: &Sample) -> Result<Vec<Sample>, PrepError> {
    let set = route_set(sample)?;
    (0..set.count).map(|k| view(sample, k)).collect()
}

/// View `k` of [`views`].
///
/// # Errors
/// `k` out of range, or a point the frames cannot take.
pub fn view(sample: &Sample, k: usize) -> Result<Sample, PrepError> {
    let mut v = sample.reframed(k)?;
    if let SampleTransform::Frenet {
        paths,
        path_lanes,
        scores,
        s_offsets,
        ..
    } = &mut v.transform
    {
        paths.truncate(1);
        path_lanes.truncate(1);
        scores.truncate(1);
        s_offsets.truncate(1);
    }
    Ok(v)
}

/// The paths of `sample`'s routes, in route order.
fn paths(sample: &Sample) -> Result<Vec<ReferencePath>, PrepError> {
    let SampleTransform::Frenet { paths, .. } = &sample.transform else {
        return Ok(Vec::new());
    };
    paths
        .iter()
        .map(|line| {
            let pts: Vec<Point2> = line.iter().map(|p| Point2::new(p[0], p[1])).collect();
            Ok(ReferencePath::new(&pts)?)
        })
        .collect()
}

/// City-frame positions of a run of sample-frame points.
fn to_city(sample: &Sample, points: &[[f32; 2]]) -> Result<Vec<Point2>, PrepError> {
    let map = sample.transform.frame_map(0)?;
    points
        .iter()
        .map(|q| map.to_city([f64::from(q[0]), f64::from(q[1])]))
        .collect()
}

/// Distance from `p` to the foot of its Frenét projection on `path`, metres.
fn offset_m(path: &ReferencePath, p: Point2) -> f64 {
    path.to_frenet(p)
        .and_then(|f| path.to_city(f.s, 0.0))
        .map_or(f64::INFINITY, |foot| foot.distance(p))
}

/// **Training label, reads the future**: the route the whole focal track
/// follows (see the module docs); `None` when the sample has no future.
///
/// # Errors
/// Not a routes sample, or a point the frames cannot take.
pub fn oracle_route(sample: &Sample) -> Result<Option<usize>, PrepError> {
    let set = route_set(sample)?;
    let Some(future) = &sample.focal_future else {
        return Ok(None);
    };
    if set.lanes == 0 {
        return Ok(Some(0));
    }
    let mut track = to_city(sample, &sample.focal_history)?;
    track.extend(to_city(sample, future)?);
    let Some(&end) = track.last() else {
        return Ok(None);
    };
    let paths = paths(sample)?;
    let mut best = (f64::NEG_INFINITY, 0);
    for (k, path) in paths.iter().enumerate().take(set.lanes) {
        let (s1, s2) = score(path, &track);
        if s1 + s2 > best.0 {
            best = (s1 + s2, k);
        }
    }
    Ok(Some(match set.cartesian {
        Some(c) if offset_m(&paths[best.1], end) > LEAVE_DISTANCE_M => c,
        _ => best.1,
    }))
}

/// Speed (m/s) over the last second of `observed` and the yaw rate (rad/s)
/// between the last two one-second windows (0 when the agent moved less than
/// 1 m in the last one, or fewer than a window and two steps are observed).
fn kinematics(observed: &[Point2]) -> (f64, f64) {
    let w = (1.0 / STEP_S).round() as usize;
    let n = observed.len();
    if n < w + 2 {
        return (0.0, 0.0);
    }
    let (ia, ib, ic) = ((n - 1).saturating_sub(2 * w), n - 1 - w, n - 1);
    let (a, b, c) = (observed[ia], observed[ib], observed[ic]);
    let moved = c.distance(b);
    if moved < 1.0 || b.distance(a) < 1e-6 {
        return (moved / (w as f64 * STEP_S), 0.0);
    }
    let h1 = (c.y - b.y).atan2(c.x - b.x);
    let h0 = (b.y - a.y).atan2(b.x - a.x);
    let between_s = (ic - ia) as f64 * STEP_S / 2.0;
    (
        moved / (w as f64 * STEP_S),
        frenet::wrap_angle(h1 - h0) / between_s,
    )
}

/// Features of every route of `sample`, in route order, from the observed
/// history only (never the future). A lane route `k`: log of its observed
/// S1 + S2 over the best; whether it is the best and whether it ties with it
/// (within [`TIE_RELATIVE`]); how far the observed motion, continued at
/// constant speed and yaw rate ([`kinematic_endpoint`]), ends from it, alone
/// and beyond the nearest route; the path's turn over the distance the agent
/// covers in the horizon at its speed, with the observed yaw rate, its size,
/// size times speed. The Cartesian candidate: a bias, the nearest route's
/// distance from that endpoint, the mean observed distance from the best
/// route, and the speed.
///
/// # Errors
/// Not a routes sample, or a point the frames cannot take.
pub fn features(sample: &Sample) -> Result<Vec<[f64; FEATURES]>, PrepError> {
    let set = route_set(sample)?;
    let observed = to_city(sample, &sample.focal_history)?;
    let paths = paths(sample)?;
    let horizon_s = sample.pred_steps as f64 * STEP_S;
    let (speed, yaw_rate) = kinematics(&observed);
    let endpoint = kinematic_endpoint(&observed, STEP_S, horizon_s);
    let last = observed.last().copied().unwrap_or(Point2::new(0.0, 0.0));
    let scores: Vec<(f64, f64)> = paths[..set.lanes]
        .iter()
        .map(|p| score(p, &observed))
        .collect();
    let best = scores.iter().map(|s| s.0 + s.1).fold(0.0, f64::max);
    let first_best = scores.iter().position(|s| s.0 + s.1 == best);
    let ends: Vec<f64> = paths[..set.lanes]
        .iter()
        .map(|p| endpoint.map_or(0.0, |e| offset_m(p, e).min(CLIP_M)))
        .collect();
    let nearest_end = ends.iter().copied().fold(CLIP_M, f64::min);
    let mut out = Vec::with_capacity(set.count);
    for (k, path) in paths[..set.lanes].iter().enumerate() {
        let (s1, s2) = scores[k];
        let rel = if best > 0.0 {
            ((s1 + s2) / best).max(1e-12).ln().max(-5.0)
        } else {
            0.0
        };
        let s_now = path.to_frenet(last).map_or(0.0, |f| f.s);
        let ahead = (speed * horizon_s).min(200.0);
        let turn =
            frenet::wrap_angle(path.tangent_angle_at(s_now + ahead) - path.tangent_angle_at(s_now));
        let mut f = [0.0; FEATURES];
        f[0] = rel;
        f[1] = f64::from(u8::from(first_best == Some(k)));
        f[2] = f64::from(u8::from(s1 + s2 >= best * (1.0 - TIE_RELATIVE)));
        f[3] = -ends[k] / 10.0;
        f[4] = -(ends[k] - nearest_end) / 10.0;
        f[5] = turn * yaw_rate;
        f[6] = turn.abs();
        f[7] = turn.abs() * speed / 10.0;
        f[8] = turn;
        out.push(f);
    }
    if set.cartesian.is_some() || set.lanes == 0 {
        let fit_m = first_best.map_or(CLIP_M, |b| {
            (1.0 / scores[b].0 - crate::select::SCORE_EPS_M).clamp(0.0, CLIP_M)
        });
        let mut f = [0.0; FEATURES];
        f[9] = 1.0;
        f[10] = if set.lanes == 0 {
            0.0
        } else {
            nearest_end / 10.0
        };
        f[11] = fit_m / 10.0;
        f[12] = speed / 10.0;
        out.push(f);
    }
    Ok(out)
}

/// A multinomial logit over a scene's routes: route `k`'s logit is
/// `weights · features[k]` ([`features`]), its probability the softmax over
/// the scene's routes. Fitted by Newton's method on the training scenes'
/// [`oracle_route`] labels, deterministic for a given list of examples.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RouteClassifier {
    /// `[FEATURES]` weights.
    pub weights: Vec<f64>,
    /// Training scenes it was fitted on (with more than one route).
    pub fitted_on: usize,
    /// Share of those whose label it ranks first.
    pub train_top1: f64,
}

/// L2 penalty of the fit (per scene, on every weight).
const RIDGE: f64 = 1e-3;
/// Newton iterations at most.
const NEWTON_STEPS: usize = 50;

impl RouteClassifier {
    /// Probabilities of the routes (summing to 1) given their features.
    pub fn probabilities(&self, features: &[[f64; FEATURES]]) -> Vec<f64> {
        softmax(&logits(&self.weights, features))
    }

    /// Fits the classifier on `(features, label)` scenes; scenes with one route
    /// teach nothing and are skipped. With no scene left the weights prefer
    /// the best-scored lane route (Frenét+'s choice).
    pub fn fit(examples: &[(Vec<[f64; FEATURES]>, usize)]) -> Self {
        let used: Vec<&(Vec<[f64; FEATURES]>, usize)> = examples
            .iter()
            .filter(|(f, label)| f.len() > 1 && *label < f.len())
            .collect();
        let mut w = vec![0.0; FEATURES];
        if used.is_empty() {
            w[1] = 1.0;
            return Self {
                weights: w,
                fitted_on: 0,
                train_top1: 0.0,
            };
        }
        let n = used.len() as f64;
        let objective = |w: &[f64]| -> f64 {
            let nll: f64 = used
                .iter()
                .map(|(f, label)| -log_softmax(&logits(w, f))[*label])
                .sum();
            nll / n + 0.5 * RIDGE * w.iter().map(|x| x * x).sum::<f64>()
        };
        let mut current = objective(&w);
        for _ in 0..NEWTON_STEPS {
            let mut grad = vec![0.0; FEATURES];
            let mut hess = vec![0.0; FEATURES * FEATURES];
            for (f, label) in &used {
                let p = softmax(&logits(&w, f));
                let mut mean = [0.0; FEATURES];
                for (pk, fk) in p.iter().zip(f.iter()) {
                    for j in 0..FEATURES {
                        mean[j] += pk * fk[j];
                    }
                }
                for j in 0..FEATURES {
                    grad[j] += mean[j] - f[*label][j];
                }
                for (pk, fk) in p.iter().zip(f.iter()) {
                    for a in 0..FEATURES {
                        for b in 0..FEATURES {
                            hess[a * FEATURES + b] += pk * (fk[a] - mean[a]) * (fk[b] - mean[b]);
                        }
                    }
                }
            }
            for j in 0..FEATURES {
                grad[j] = grad[j] / n + RIDGE * w[j];
                for b in 0..FEATURES {
                    hess[j * FEATURES + b] /= n;
                }
                hess[j * FEATURES + j] += RIDGE;
            }
            let Some(step) = solve(&hess, &grad) else {
                break;
            };
            // Damped: halve the step until the objective does not rise.
            let mut t = 1.0;
            let mut accepted = false;
            for _ in 0..30 {
                let trial: Vec<f64> = w.iter().zip(&step).map(|(a, s)| a - t * s).collect();
                let value = objective(&trial);
                if value.is_finite() && value <= current {
                    let gain = current - value;
                    w = trial;
                    current = value;
                    accepted = gain > 1e-12;
                    break;
                }
                t /= 2.0;
            }
            if !accepted {
                break;
            }
        }
        let top1 = used
            .iter()
            .filter(|(f, label)| argmax(&logits(&w, f)) == *label)
            .count() as f64
            / n;
        Self {
            weights: w,
            fitted_on: used.len(),
            train_top1: top1,
        }
    }
}

fn logits(w: &[f64], features: &[[f64; FEATURES]]) -> Vec<f64> {
    features
        .iter()
        .map(|f| f.iter().zip(w).map(|(a, b)| a * b).sum())
        .collect()
}

fn log_softmax(x: &[f64]) -> Vec<f64> {
    let max = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let lse = max + x.iter().map(|v| (v - max).exp()).sum::<f64>().ln();
    x.iter().map(|v| v - lse).collect()
}

fn softmax(x: &[f64]) -> Vec<f64> {
    log_softmax(x).into_iter().map(f64::exp).collect()
}

/// Index of the largest value (the first of equals).
pub fn argmax(x: &[f64]) -> usize {
    let mut best = 0;
    for (i, v) in x.iter().enumerate() {
        if *v > x[best] {
            best = i;
        }
    }
    best
}

/// Solves `a x = b` (`a` row-major, symmetric positive definite) by Gaussian
/// elimination with partial pivoting; `None` when singular.
fn solve(a: &[f64], b: &[f64]) -> Option<Vec<f64>> {
    let n = b.len();
    let mut m: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            let mut row = a[i * n..(i + 1) * n].to_vec();
            row.push(b[i]);
            row
        })
        .collect();
    for col in 0..n {
        let pivot = (col..n).max_by(|&x, &y| m[x][col].abs().total_cmp(&m[y][col].abs()))?;
        if m[pivot][col].abs() < 1e-12 {
            return None;
        }
        m.swap(col, pivot);
        let (top, rest) = m.split_at_mut(col + 1);
        let pivot_row = &top[col];
        for row in rest.iter_mut() {
            let factor = row[col] / pivot_row[col];
            for (x, p) in row[col..].iter_mut().zip(&pivot_row[col..]) {
                *x -= factor * p;
            }
        }
    }
    let mut x = vec![0.0; n];
    for i in (0..n).rev() {
        let tail: f64 = (i + 1..n).map(|k| m[i][k] * x[k]).sum();
        x[i] = (m[i][n] - tail) / m[i][i];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Routes whose predictions end this close (metres, the Argoverse miss
/// threshold) share their modes ([`merge_close_routes`]).
pub const ROUTE_MERGE_M: f64 = 2.0;

/// Route probabilities for sharing K when some routes end together: in
/// probability order (ties to the earlier route), a route whose predicted
/// endpoint (`ends`, city frame; `None`: unknown, never merged) lies within
/// [`ROUTE_MERGE_M`] of a kept route's gives that route its probability and
/// gets 0. A mode on the kept route is within the miss threshold of where the
/// merged one ends, so a mode of its own would add little.
pub fn merge_close_routes(probabilities: &[f64], ends: &[Option<Point2>]) -> Vec<f64> {
    let n = probabilities.len();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| {
        probabilities[b]
            .total_cmp(&probabilities[a])
            .then(a.cmp(&b))
    });
    let mut out = vec![0.0; n];
    let mut kept: Vec<usize> = Vec::new();
    for &r in &order {
        let into = ends.get(r).copied().flatten().and_then(|e| {
            kept.iter().copied().find(|&k| {
                ends.get(k)
                    .copied()
                    .flatten()
                    .is_some_and(|ke| ke.distance(e) <= ROUTE_MERGE_M)
            })
        });
        match into {
            Some(k) => out[k] += probabilities[r],
            None => {
                out[r] += probabilities[r];
                kept.push(r);
            }
        }
    }
    out
}

/// Worth of a route's next mode against its previous one in [`allocate_modes`].
pub const ROUTE_MODE_DECAY: f64 = 0.3;

/// How `k` modes are shared over routes with `probabilities`: one at a time,
/// each to the route whose next mode is worth most, a route's `n`-th extra mode
/// being worth `p · ROUTE_MODE_DECAY^n` (ties to the earlier route). The first
/// goes to the most probable route; every route at least 0.3 times as probable
/// as the best gets a mode before the best gets its second, so the modes cover
/// the likely routes before they refine one: for minFDE, a mode on the route
/// the future takes is worth far more than a fourth mode on another.
/// Non-finite or negative probabilities count as 0 (all zero: equal shares).
pub fn allocate_modes(probabilities: &[f64], k: usize) -> Vec<usize> {
    let n = probabilities.len();
    let mut out = vec![0usize; n];
    if n == 0 {
        return out;
    }
    let clean: Vec<f64> = probabilities
        .iter()
        .map(|&x| if x.is_finite() && x > 0.0 { x } else { 0.0 })
        .collect();
    let p = if clean.iter().sum::<f64>() > 0.0 {
        clean
    } else {
        vec![1.0; n]
    };
    let mut worth = p.clone();
    for _ in 0..k {
        let best = argmax(&worth);
        out[best] += 1;
        worth[best] *= ROUTE_MODE_DECAY;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn modes_cover_the_likely_routes_first_and_the_best_gets_one() {
        // 0.7, 0.21 (0.7 · 0.3), 0.25, 0.063, 0.075, 0.05: the best, the
        // second, the best again, the second again, then the third.
        assert_eq!(allocate_modes(&[0.7, 0.25, 0.05], 6), vec![3, 2, 1]);
        assert_eq!(
            allocate_modes(&[0.67, 0.11, 0.11, 0.11, 0.0], 6),
            vec![3, 1, 1, 1, 0]
        );
        assert_eq!(allocate_modes(&[0.99, 0.01], 6), vec![5, 1]);
        assert_eq!(allocate_modes(&[1.0], 6), vec![6]);
        assert_eq!(allocate_modes(&[0.1, 0.1, 0.8], 1), vec![0, 0, 1]);
        assert_eq!(allocate_modes(&[0.5, 0.5], 3), vec![2, 1]);
        assert_eq!(allocate_modes(&[0.2; 5], 6), vec![2, 1, 1, 1, 1]);
        assert_eq!(allocate_modes(&[f64::NAN, 1.0], 2), vec![0, 2]);
        assert_eq!(allocate_modes(&[0.0, 0.0], 2), vec![1, 1]);
        assert_eq!(allocate_modes(&[0.3, 0.7], 0), vec![0, 0]);
    }

    #[test]
    fn routes_that_end_together_share_their_modes() {
        let at = |x: f64| Some(Point2::new(x, 0.0));
        // Route 2 ends 1 m from route 0: merged into it; route 1 parts.
        let p = [0.5, 0.3, 0.2];
        let merged = merge_close_routes(&p, &[at(0.0), at(10.0), at(1.0)]);
        assert_eq!(merged, vec![0.7, 0.3, 0.0]);
        assert_eq!(allocate_modes(&merged, 6), vec![3, 3, 0]);
        // Unknown ends never merge; the order is by probability.
        assert_eq!(
            merge_close_routes(&p, &[at(0.0), None, at(0.5)]),
            vec![0.7, 0.3, 0.0]
        );
        assert_eq!(
            merge_close_routes(&[0.2, 0.8], &[at(0.0), at(1.5)]),
            vec![0.0, 1.0]
        );
        assert_eq!(merge_close_routes(&p, &[None, None, None]), p.to_vec());
    }

    #[test]
    fn the_classifier_learns_a_separable_rule_and_is_deterministic() {
        // Route 0 or 1; the label is whichever has the larger feature 3.
        let mut rng = common::SplitMix64::new(7);
        let examples: Vec<(Vec<[f64; FEATURES]>, usize)> = (0..400)
            .map(|_| {
                let mut a = [0.0; FEATURES];
                let mut b = [0.0; FEATURES];
                a[3] = rng.uniform(-1.0, 1.0);
                b[3] = rng.uniform(-1.0, 1.0);
                let label = usize::from(b[3] > a[3]);
                (vec![a, b], label)
            })
            .collect();
        let c = RouteClassifier::fit(&examples);
        assert!(c.train_top1 > 0.95, "{c:?}");
        assert_eq!(c, RouteClassifier::fit(&examples));
        let p = c.probabilities(&examples[0].0);
        assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert_eq!(argmax(&p), examples[0].1);
    }
}
