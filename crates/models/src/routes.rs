//! Any predictor over the routes of a [`prep::Frame::FrenetRoutes`] sample:
//! [`RouteForecaster`] expresses each scene along every route
//! ([`prep::routes::views`]), shares the K modes over the routes by the route
//! classifier's probabilities ([`prep::routes::allocate_modes`]), asks the
//! wrapped predictor (trained on each training scene along its labelled route,
//! [`label_views`]) for each route's modes in that route's frame (each view
//! holds its route alone, so the predictor keeps its modes on it), and tags
//! every mode with its route, so each returns to the city frame through its
//! own path.
//!
//! Routes whose most probable modes end within
//! [`routes::ROUTE_MERGE_M`] of a more probable route's are one route for the
//! sharing ([`routes::merge_close_routes`]): a mode on that route is already
//! within the miss threshold of theirs, so K goes where the routes part.
//!
//! A mode's probability is its route's probability times the mode's own
//! within the route (renormalized over the modes taken; equal shares for a
//! deterministic predictor); the modes come out most probable first.

use prep::Sample;
use prep::routes::{self, RouteClassifier};

use crate::error::ModelError;
use crate::forecast::{Forecast, Forecaster, Mode};

/// Every training sample along its labelled route ([`routes::oracle_route`]);
/// samples without a future are kept as they are (they are never trained on).
///
/// # Errors
/// A sample that is not a routes sample, or one that cannot be reframed.
pub fn label_views(samples: &[Sample]) -> Result<Vec<Sample>, ModelError> {
    samples
        .iter()
        .map(|s| {
            Ok(match routes::oracle_route(s).map_err(prep_error)? {
                Some(k) => routes::view(s, k).map_err(prep_error)?,
                None => s.clone(),
            })
        })
        .collect()
}

/// Fits the route classifier on the training samples' labels.
///
/// # Errors
/// As [`label_views`].
pub fn fit_classifier(samples: &[Sample]) -> Result<RouteClassifier, ModelError> {
    let mut examples = Vec::with_capacity(samples.len());
    for s in samples {
        if let Some(label) = routes::oracle_route(s).map_err(prep_error)? {
            examples.push((routes::features(s).map_err(prep_error)?, label));
        }
    }
    Ok(RouteClassifier::fit(&examples))
}

fn prep_error(e: prep::PrepError) -> ModelError {
    ModelError::Data(e.to_string())
}

/// A predictor run along every route of each scene (see the module docs).
pub struct RouteForecaster {
    /// The predictor, trained on label views.
    pub inner: Box<dyn Forecaster>,
    /// The route probabilities.
    pub classifier: RouteClassifier,
}

impl Forecaster for RouteForecaster {
    fn predict(&self, samples: &[&Sample], k: usize) -> Result<Vec<Forecast>, ModelError> {
        // Every sample's routes and their probabilities.
        let mut views: Vec<Sample> = Vec::new();
        let mut probabilities: Vec<Vec<f64>> = Vec::with_capacity(samples.len());
        for s in samples {
            let p = self
                .classifier
                .probabilities(&routes::features(s).map_err(prep_error)?);
            let these = routes::views(s).map_err(prep_error)?;
            if these.len() != p.len() {
                return Err(ModelError::Data(format!(
                    "sample {}: {} routes, {} route probabilities",
                    s.scenario_id,
                    these.len(),
                    p.len()
                )));
            }
            views.extend(these);
            probabilities.push(p);
        }
        let refs: Vec<&Sample> = views.iter().collect();
        let forecasts = self.inner.predict(&refs, k)?;
        if forecasts.len() != refs.len() {
            return Err(ModelError::Data(format!(
                "{} forecasts for {} route views",
                forecasts.len(),
                refs.len()
            )));
        }
        let mut first_view = 0;
        let mut out = Vec::with_capacity(samples.len());
        for p in &probabilities {
            let here = first_view..first_view + p.len();
            first_view += p.len();
            let own = &forecasts[here.clone()];
            // Where each route's most probable mode ends, city frame: routes
            // that end together share their modes.
            let ends: Vec<Option<frenet::Point2>> = own
                .iter()
                .zip(&views[here])
                .map(|(f, v)| best_end(f, v))
                .collect();
            let merged = routes::merge_close_routes(p, &ends);
            let shares = routes::allocate_modes(&merged, k);
            // Routes in probability order (ties by route), with their shares.
            let mut plan: Vec<(usize, f64, usize)> =
                (0..p.len()).map(|r| (r, merged[r], shares[r])).collect();
            plan.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
            out.push(combine(&plan, own, k));
        }
        Ok(out)
    }
}

/// The last point of `f`'s most probable mode (its first without
/// probabilities) in the city frame, through `view`'s route.
fn best_end(f: &Forecast, view: &Sample) -> Option<frenet::Point2> {
    let m = match &f.probabilities {
        Some(q) if q.len() == f.modes.len() && !q.is_empty() => routes::argmax(q),
        _ => 0,
    };
    let last = f.modes.get(m)?.points_sample.last()?;
    let map = view.transform.frame_map(0).ok()?;
    map.to_city([f64::from(last[0]), f64::from(last[1])]).ok()
}

/// The modes of one sample from its routes' forecasts (`own[route]`), `plan`
/// giving `(route, probability, share)` most probable first.
fn combine(plan: &[(usize, f64, usize)], own: &[Forecast], k: usize) -> Forecast {
    // Candidates (probability, within-route rank, route, mode).
    let mut taken: Vec<(f64, usize, usize, Mode)> = Vec::new();
    let mut spare: Vec<(f64, usize, usize, Mode)> = Vec::new();
    for &(route, p_route, share) in plan {
        let f = &own[route];
        let q: Vec<f64> = match &f.probabilities {
            Some(q) if q.len() == f.modes.len() => q.clone(),
            _ => vec![1.0; f.modes.len()],
        };
        // The route's modes, its own most probable first (stable).
        let mut order: Vec<usize> = (0..f.modes.len()).collect();
        order.sort_by(|&a, &b| q[b].total_cmp(&q[a]).then(a.cmp(&b)));
        let mass: f64 = order.iter().take(share.max(1)).map(|&m| q[m]).sum();
        for (rank, &m) in order.iter().enumerate() {
            let mode = Mode {
                path: route,
                points_sample: f.modes[m].points_sample.clone(),
            };
            let share_of_route = if mass > 0.0 { q[m] / mass } else { 0.0 };
            let item = (p_route * share_of_route, rank, route, mode);
            if rank < share {
                taken.push(item);
            } else {
                spare.push(item);
            }
        }
    }
    // A route with fewer modes than its share leaves room: fill it with the
    // most probable spare modes.
    if taken.len() < k {
        spare.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        let room = k - taken.len();
        taken.extend(spare.into_iter().take(room));
    }
    taken.truncate(k);
    taken.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.2.cmp(&b.2)).then(a.1.cmp(&b.1)));
    let total: f64 = taken.iter().map(|t| t.0).sum();
    let n = taken.len().max(1) as f64;
    let probabilities = taken
        .iter()
        .map(|t| {
            if total > 0.0 && total.is_finite() {
                t.0 / total
            } else {
                1.0 / n
            }
        })
        .collect();
    Forecast {
        modes: taken.into_iter().map(|t| t.3).collect(),
        probabilities: Some(probabilities),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn forecast(n: usize, probabilities: Option<Vec<f64>>) -> Forecast {
        Forecast {
            modes: (0..n)
                .map(|m| Mode {
                    path: 0,
                    points_sample: vec![[m as f32, 0.0]],
                })
                .collect(),
            probabilities,
        }
    }

    #[test]
    fn modes_are_shared_by_route_probability_and_a_short_route_leaves_room() {
        // Route 1 most probable with 4 modes, route 0 with 2; route 0's
        // predictor gives only one mode, so a fifth of route 1 fills its place.
        let plan = [(1, 0.7, 4), (0, 0.3, 2)];
        let own = [
            forecast(1, None),
            forecast(6, Some(vec![0.5, 0.1, 0.1, 0.1, 0.1, 0.1])),
        ];
        let f = combine(&plan, &own, 6);
        assert_eq!(f.modes.len(), 6);
        let routes: Vec<usize> = f.modes.iter().map(|m| m.path).collect();
        assert_eq!(routes.iter().filter(|&&r| r == 1).count(), 5);
        assert_eq!(routes.iter().filter(|&&r| r == 0).count(), 1);
        let p = f.probabilities.expect("probabilities");
        assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!(p.windows(2).all(|w| w[0] >= w[1]), "{p:?}");
        assert_eq!(f.modes[0].path, 1, "route 1's best mode first");
    }
}
