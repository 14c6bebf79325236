//! Stage 4: the report's figures: per-domain bars, Fig. 5 (every model in the
//! Cartesian and Frenét+ frames on one scenario of each unseen domain), Fig. 3
//! (reference path selection), the domain figures, Fig. 6 (error contours).

use std::path::{Path, PathBuf};

use frenet::Point2;
use prep::Frame;
use shift::Subset;

use super::jobs::JobResults;
use super::spec::{Pair, Plan, RunKey};
use crate::run::{K, SplitPrediction};
use crate::{Benchmark, Result, create_dir, io_error};

/// The figures drawn, in page order.
pub(crate) struct Figures {
    /// Their entries on the page (path relative to the report, caption).
    pub page: Vec<report::html::Figure>,
    /// Their files.
    pub paths: Vec<PathBuf>,
    /// Fig. 6: the largest |Frenét error − Cartesian error| on its grid, metres.
    pub fig6_max_difference_m: f64,
}

impl Figures {
    fn add(&mut self, path: PathBuf, caption: String, wide: bool) {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        self.page.push(report::html::Figure {
            path: format!("figures/{name}"),
            caption,
            wide,
        });
        self.paths.push(path);
    }
}

/// Draws every figure into `out/figures` and removes the PNGs an earlier run
/// drew there that this one did not (another seed's scenarios, a model no
/// longer run).
///
/// # Errors
/// A figure cannot be drawn or written, or the folder cannot be cleaned.
pub(crate) fn draw(
    bench: &Benchmark,
    plan: &Plan<'_>,
    results: &JobResults<'_>,
    rows: &[eval::TableRow],
) -> Result<Figures> {
    let dir = plan.spec.out.join("figures");
    create_dir(&dir)?;
    let mut figures = Figures {
        page: Vec::new(),
        paths: Vec::new(),
        fig6_max_difference_m: 0.0,
    };
    let bars = dir.join("domain_bars.png");
    report::plot_domain_bars(rows, &bench.manifest.config.unseen, &bars)?;
    figures.add(
        bars,
        format!(
            "minFDE (K = {K}) per domain for every model and frame: seen domains (val_report) left, unseen (test) on grey."
        ),
        true,
    );
    let scenarios = fig5_scenarios(bench)?;
    // Fig. 5 for every model run in both frames, from its first seed's run.
    let unseen = |model, frame| {
        let run = RunKey {
            pair: Pair { model, frame },
            seed: plan.seeds[0],
        };
        results.pairs.get(&run).map(|p| &p.unseen)
    };
    for model in &plan.spec.models {
        let (Some(c), Some(f)) = (
            unseen(model.as_str(), Frame::Cartesian),
            unseen(model.as_str(), Frame::Frenet),
        ) else {
            continue;
        };
        for s in &scenarios {
            if let Some((path, domain)) = fig5(&dir, model, s, c, f)? {
                figures.add(
                    path,
                    format!(
                        "Fig. 5, {model} on unseen domain {domain}, scenario {}: history (blue dots), ground truth (green), every Cartesian (vermilion) and Frenét+ (purple) mode; minFDE in the legend.",
                        s.id
                    ),
                    false,
                );
            }
        }
    }
    for s in &scenarios {
        let path = dir.join(format!("fig3_selection_{}.png", s.id));
        let sel =
            report::plot_selection(s, &prep::NormalizerConfig::default(), &path, (1000, 1000));
        match sel {
            Ok(sel) => figures.add(
                path,
                format!(
                    "Fig. 3, reference path selection on scenario {}: {} candidate path(s) ranked by S1 + S2 on the observed history only; the chosen one in red.",
                    s.id, sel.candidates
                ),
                false,
            ),
            Err(report::ReportError::NoCandidates(_)) => {}
            Err(e) => return Err(e.into()),
        }
    }
    let [domains, overlap] = crate::dataset::draw_domain_figures(&bench.manifest, &dir)?;
    figures.add(
        domains,
        "The road-geometry domains: 21 features per scenario, PCA to 2-D, K-Means; numbers at the centres, squares unseen.".into(),
        false,
    );
    figures.add(
        overlap,
        "Fig. 2: how each pair of domains overlaps in the PCA plane (row over column); * unseen."
            .into(),
        false,
    );
    let fig6_path = dir.join("fig6_error_contours.png");
    figures.fig6_max_difference_m = fig6(&fig6_path)?;
    figures.add(
        fig6_path,
        format!(
            "Fig. 6: Frenét vs Cartesian error of a predicted point on a bend; largest difference within ±8 m: {:.3} m.",
            figures.fig6_max_difference_m
        ),
        true,
    );
    for entry in std::fs::read_dir(&dir).map_err(|e| io_error(&dir, e))? {
        let path = entry.map_err(|e| io_error(&dir, e))?.path();
        if path.extension().is_some_and(|x| x == "png") && !figures.paths.contains(&path) {
            std::fs::remove_file(&path)
                .map_err(|e| io_error(&path, format!("cannot remove: {e}")))?;
        }
    }
    Ok(figures)
}

fn points(v: &[[f64; 2]]) -> Vec<Point2> {
    v.iter().map(|p| Point2::new(p[0], p[1])).collect()
}

/// The unseen scenarios of Fig. 5: the first test scenario of each unseen
/// domain, read from its file (map and history) with one reader for all.
fn fig5_scenarios(bench: &Benchmark) -> Result<Vec<scene::Scenario>> {
    let entries: Vec<&shift::Entry> = bench
        .manifest
        .config
        .unseen
        .iter()
        .filter_map(|&d| {
            bench
                .manifest
                .scenarios
                .iter()
                .find(|e| e.domain == d && e.split == Subset::Test)
        })
        .collect();
    if entries.is_empty() {
        return Ok(Vec::new());
    }
    let (kind, read) = shift::bench::reader(&bench.manifest, &entries, "the unseen domains")?;
    let mut out = Vec::new();
    for entry in entries {
        let scenarios = scene::dataset::read_file(Path::new(&entry.file), kind, &read)?;
        out.extend(scenarios.into_iter().filter(|s| s.id == entry.id));
    }
    Ok(out)
}

/// Fig. 5 of one model on one scenario: every mode of its Cartesian and Frenét+
/// runs (from their unseen predictions), minFDE in the legend. `None` when either
/// run has no prediction for the scenario.
fn fig5(
    dir: &Path,
    model: &str,
    s: &scene::Scenario,
    cartesian: &SplitPrediction,
    frenet: &SplitPrediction,
) -> Result<Option<(PathBuf, usize)>> {
    let (Some(c), Some(f)) = (
        cartesian.scenarios.iter().find(|c| c.id == s.id),
        frenet.scenarios.iter().find(|f| f.id == s.id),
    ) else {
        return Ok(None);
    };
    let focal = s.focal_track();
    let history: Vec<Point2> = (0..s.obs_steps).filter_map(|t| focal.position(t)).collect();
    let truth: Vec<Point2> = (s.obs_steps..s.steps())
        .filter_map(|t| focal.position(t))
        .collect();
    let a: Vec<Vec<Point2>> = c.modes.iter().map(|m| points(m)).collect();
    let b: Vec<Vec<Point2>> = f.modes.iter().map(|m| points(m)).collect();
    let gt = points(&c.ground_truth);
    let min_fde = |modes: &[Vec<Point2>], probabilities: Option<&[f64]>| {
        eval::evaluate(
            &eval::Forecast {
                modes,
                probabilities,
            },
            &gt,
            K,
        )
        .map(|m| m.min_fde)
    };
    let modes = |n: usize| {
        if n == 1 {
            "1 mode".to_string()
        } else {
            format!("{n} modes")
        }
    };
    let name_a = format!(
        "Cartesian: {}, minFDE {:.2} m",
        modes(a.len()),
        min_fde(&a, c.probabilities.as_deref())?
    );
    let name_b = format!(
        "Frenét+: {}, minFDE {:.2} m",
        modes(b.len()),
        min_fde(&b, f.probabilities.as_deref())?
    );
    let title = format!("{model}, unseen domain {}, scenario {}", c.domain, c.id);
    let path = dir.join(format!("fig5_{model}_{}.png", c.id));
    report::plot_predictions(
        s.map.as_deref(),
        &history,
        &truth,
        [
            report::Variant {
                name: &name_a,
                modes: &a,
                probabilities: c.probabilities.as_deref(),
            },
            report::Variant {
                name: &name_b,
                modes: &b,
                probabilities: f.probabilities.as_deref(),
            },
        ],
        &title,
        &path,
    )?;
    Ok(Some((path, c.domain)))
}

/// Fig. 6 on a quarter circle of radius 20 m sampled every 3°; returns the largest
/// |Frenét error − Cartesian error| within ±8 m.
fn fig6(path_out: &Path) -> Result<f64> {
    let arc: Vec<Point2> = (0..=30)
        .map(|k| {
            let a = (3.0 * f64::from(k)).to_radians();
            Point2::new(20.0 * a.cos(), 20.0 * a.sin())
        })
        .collect();
    let path = frenet::ReferencePath::new(&arc)?;
    Ok(report::plot_error_contours(
        &path,
        path.length_m() / 2.0,
        8.0,
        path_out,
    )?)
}
