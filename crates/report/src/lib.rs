//! Figures, drawn with plotters into PNG files, each with a title, labelled axes
//! and a legend. Text uses DejaVu Sans embedded in the binary (the `dejavu`
//! crate), so no system font is needed. Colours are Okabe–Ito where series must
//! be told apart.

mod bars;
pub mod html;
pub mod tables;

pub use bars::{FRAME_COLOURS, frame_colour, plot_domain_bars};

use std::path::Path;

use frenet::Point2;
use plotters::prelude::*;
use prep::{NormalizerConfig, candidate_paths, rank};
use scene::Scenario;

/// Why a figure could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The scenario has no lane map.
    #[error("scenario {0} has no lane map")]
    NoMap(String),
    /// The focal track lacks an observed position.
    #[error("scenario {0}: the focal track is missing at an observed step")]
    FocalIncomplete(String),
    /// No candidate reference path was found.
    #[error("scenario {0}: no candidate reference path near the focal agent")]
    NoCandidates(String),
    /// Drawing or encoding failed.
    #[error("cannot draw {path}: {message}")]
    Draw {
        /// The output file.
        path: String,
        /// What failed.
        message: String,
    },
}

/// Light grey: lanes of the map.
pub const LANE_COLOUR: RGBColor = RGBColor(215, 215, 215);
/// Mid grey: candidate reference paths.
pub const CANDIDATE_COLOUR: RGBColor = RGBColor(130, 130, 130);
/// Red: the selected reference path.
pub const SELECTED_COLOUR: RGBColor = RGBColor(220, 40, 40);
/// Blue: observed positions.
pub const OBSERVED_COLOUR: RGBColor = RGBColor(30, 90, 220);
/// Black: projections of observed positions onto the selected path.
pub const PROJECTION_COLOUR: RGBColor = RGBColor(0, 0, 0);
/// Green: the ground-truth future (drawn for reference; it plays no part in selection).
pub const FUTURE_COLOUR: RGBColor = RGBColor(40, 160, 60);

/// What [`plot_selection`] drew.
#[derive(Clone, Debug, PartialEq)]
pub struct SelectionFigure {
    /// Candidate paths drawn.
    pub candidates: usize,
    /// Index of the selected candidate.
    pub selected: usize,
    /// Its S1 + S2 score.
    pub score: f64,
    /// The score lines printed in the figure, best first:
    /// `#rank  S1 … S2 … (1/m)`, the chosen one marked.
    pub labels: Vec<String>,
}

/// `n` candidates in words: "1 candidate", "3 candidates".
pub fn candidates_phrase(n: usize) -> String {
    format!("{n} candidate{}", if n == 1 { "" } else { "s" })
}

/// How many candidates the selection figure lists by score.
pub const SELECTION_LISTED: usize = 10;

/// The paper's Fig. 3, with a title (candidates, the chosen S1 + S2), axes in
/// metres from the view centre and a legend: map lanes (light grey), candidate
/// centerlines (grey, each labelled `#rank` where it leaves the view or ends),
/// the selected one (red, thick), the observed trajectory (blue dots) with lines
/// to its projections on the selected path (black), and the future (green; drawn
/// for reference, never used to select). A box lists the best
/// [`SELECTION_LISTED`] candidates with their S1 and S2 scores.
///
/// # Errors
/// No map, no candidate, or the file cannot be written.
pub fn plot_selection(
    scenario: &Scenario,
    config: &NormalizerConfig,
    out: &Path,
    size_px: (u32, u32),
) -> Result<SelectionFigure, ReportError> {
    let map = scenario
        .map
        .as_ref()
        .ok_or_else(|| ReportError::NoMap(scenario.id.clone()))?;
    let focal = scenario.focal_track();
    let observed: Vec<Point2> = (0..scenario.obs_steps)
        .map(|t| focal.position(t))
        .collect::<Option<_>>()
        .ok_or_else(|| ReportError::FocalIncomplete(scenario.id.clone()))?;
    let future: Vec<Point2> = (scenario.obs_steps..scenario.steps())
        .filter_map(|t| focal.position(t))
        .collect();
    let step_s = 1.0 / scenario.step_hz.max(1e-9);
    let candidates = candidate_paths(
        map,
        &observed,
        step_s,
        scenario.pred_steps as f64 * step_s,
        &config.candidates,
    );
    let ranked = rank(&candidates.paths, &observed);
    let best = *ranked
        .first()
        .ok_or_else(|| ReportError::NoCandidates(scenario.id.clone()))?;
    let selected = &candidates.paths[best.index].path;

    // View: the trajectory plus 40 m, square in metres.
    let pts = observed.iter().chain(&future);
    let (mut lo, mut hi) = ((f64::MAX, f64::MAX), (f64::MIN, f64::MIN));
    for p in pts {
        lo = (lo.0.min(p.x), lo.1.min(p.y));
        hi = (hi.0.max(p.x), hi.1.max(p.y));
    }
    let half = ((hi.0 - lo.0).max(hi.1 - lo.1) / 2.0 + 40.0).max(40.0);
    let centre = ((lo.0 + hi.0) / 2.0, (lo.1 + hi.1) / 2.0);
    let aspect = f64::from(size_px.0) / f64::from(size_px.1.max(1));
    let x_range = (-half * aspect.max(1.0))..(half * aspect.max(1.0));
    let y_range = (-half / aspect.min(1.0))..(half / aspect.min(1.0));
    let rel = |p: &Point2| (p.x - centre.0, p.y - centre.1);
    let id: String = if scenario.id.chars().count() > 14 {
        scenario.id.chars().take(13).chain(['…']).collect()
    } else {
        scenario.id.clone()
    };
    let title = format!(
        "Path selection, scenario {id}: {}, chosen S1 + S2 = {:.2}",
        candidates_phrase(candidates.paths.len()),
        best.score
    );
    let mut labels: Vec<String> = ranked
        .iter()
        .take(SELECTION_LISTED)
        .enumerate()
        .map(|(r, c)| {
            format!(
                "#{}  S1 {:.3}  S2 {:.3}{}",
                r + 1,
                c.s1,
                c.s2,
                if r == 0 { "  chosen" } else { "" }
            )
        })
        .collect();
    if ranked.len() > SELECTION_LISTED {
        labels.push(format!("… {} more", ranked.len() - SELECTION_LISTED));
    }
    // Where each candidate's rank is written: the vertex inside the view that
    // lies farthest from every other candidate (where its path is alone), away
    // from the labels already placed; later along the path on ties.
    let inside = |p: &(f64, f64)| p.0.abs() < x_range.end * 0.9 && p.1.abs() < y_range.end * 0.9;
    let shown: Vec<Vec<(f64, f64)>> = ranked
        .iter()
        .map(|c| {
            candidates.paths[c.index]
                .path
                .vertices()
                .iter()
                .map(rel)
                .filter(inside)
                .collect()
        })
        .collect();
    let mut rank_at: Vec<(usize, (f64, f64))> = Vec::new();
    for (r, own) in shown.iter().enumerate().take(SELECTION_LISTED) {
        let clearance = |p: &(f64, f64)| {
            let others = shown
                .iter()
                .enumerate()
                .filter(|(o, _)| *o != r)
                .flat_map(|(_, v)| v.iter());
            let labels = rank_at.iter().map(|(_, q)| q);
            others
                .chain(labels)
                .map(|q| (q.0 - p.0).hypot(q.1 - p.1))
                .fold(f64::INFINITY, f64::min)
        };
        let best = own
            .iter()
            .enumerate()
            .map(|(i, p)| (clearance(p), i, *p))
            .max_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        if let Some((_, _, p)) = best {
            rank_at.push((r + 1, p));
        }
    }

    draw_png(out, size_px, |root| {
        let draw_err = |e: &dyn std::fmt::Display| e.to_string();
        let mut chart = ChartBuilder::on(root)
            .margin(16)
            .caption(&title, ("sans-serif", 20))
            .x_label_area_size(45)
            .y_label_area_size(55)
            .build_cartesian_2d(x_range, y_range)
            .map_err(|e| draw_err(&e))?;
        draw_axes(&mut chart, MAP_X_DESC, "y (m)")?;
        let line = |v: &[Point2]| v.iter().map(rel).collect::<Vec<_>>();
        let key = |c: RGBColor, w: u32| {
            move |(x, y): (i32, i32)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(w))
        };
        let near = map.lanes_within(Point2::new(centre.0, centre.1), half * 1.5);
        for (k, &(i, _)) in near.iter().enumerate() {
            let series = chart
                .draw_series(LineSeries::new(
                    line(&map.lane(i).centerline),
                    LANE_COLOUR.stroke_width(2),
                ))
                .map_err(|e| draw_err(&e))?;
            if k == 0 {
                series.label("map lanes").legend(key(LANE_COLOUR, 3));
            }
        }
        for (k, c) in candidates.paths.iter().enumerate() {
            let series = chart
                .draw_series(LineSeries::new(
                    line(c.path.vertices()),
                    CANDIDATE_COLOUR.stroke_width(3),
                ))
                .map_err(|e| draw_err(&e))?;
            if k == 0 {
                series
                    .label("candidate paths")
                    .legend(key(CANDIDATE_COLOUR, 3));
            }
        }
        chart
            .draw_series(LineSeries::new(
                line(selected.vertices()),
                SELECTED_COLOUR.stroke_width(5),
            ))
            .map_err(|e| draw_err(&e))?
            .label("selected reference path")
            .legend(key(SELECTED_COLOUR, 5));
        let mut sweep = selected.sweep();
        for &p in &observed {
            if let Ok(f) = sweep.to_frenet(p)
                && let Ok(foot) = selected.to_cartesian(f.s, 0.0)
            {
                chart
                    .draw_series(LineSeries::new(
                        vec![rel(&p), rel(&foot)],
                        PROJECTION_COLOUR.stroke_width(1),
                    ))
                    .map_err(|e| draw_err(&e))?;
            }
        }
        chart
            .draw_series(
                future
                    .iter()
                    .map(|p| Circle::new(rel(p), 3, FUTURE_COLOUR.filled())),
            )
            .map_err(|e| draw_err(&e))?
            .label("future (not used for selection)")
            .legend(|(x, y)| Circle::new((x + 10, y), 3, FUTURE_COLOUR.filled()));
        chart
            .draw_series(
                observed
                    .iter()
                    .map(|p| Circle::new(rel(p), 4, OBSERVED_COLOUR.filled())),
            )
            .map_err(|e| draw_err(&e))?
            .label("observed, with projections (black)")
            .legend(|(x, y)| Circle::new((x + 10, y), 4, OBSERVED_COLOUR.filled()));
        // Ranks, worst first so the chosen one's label is on top.
        chart
            .draw_series(rank_at.iter().rev().map(|&(r, p)| {
                let colour = if r == 1 {
                    SELECTED_COLOUR
                } else {
                    RGBColor(60, 60, 60)
                };
                EmptyElement::at(p)
                    + Text::new(
                        format!("#{r}"),
                        (4, -18),
                        ("sans-serif", 15)
                            .into_font()
                            .style(FontStyle::Bold)
                            .color(&colour),
                    )
            }))
            .map_err(|e| draw_err(&e))?;
        draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        draw_text_box(
            root,
            "scores (1/m), best first",
            &labels,
            SeriesLabelPosition::LowerRight,
        )
    })?;
    Ok(SelectionFigure {
        candidates: candidates.paths.len(),
        selected: best.index,
        score: best.score,
        labels,
    })
}

/// Ten distinct colours for domains 0–9 (cycled beyond).
pub const DOMAIN_COLOURS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

fn colour(d: usize) -> RGBColor {
    DOMAIN_COLOURS[d % DOMAIN_COLOURS.len()]
}

fn bounds(points: &[([f64; 2], usize)]) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
    for (p, _) in points {
        lo = [lo[0].min(p[0]), lo[1].min(p[1])];
        hi = [hi[0].max(p[0]), hi[1].max(p[1])];
    }
    if lo[0] > hi[0] {
        return (-1.0..1.0, -1.0..1.0);
    }
    let pad = |a: f64, b: f64| ((b - a) * 0.05).max(1e-6);
    (
        (lo[0] - pad(lo[0], hi[0]))..(hi[0] + pad(lo[0], hi[0])),
        (lo[1] - pad(lo[1], hi[1]))..(hi[1] + pad(lo[1], hi[1])),
    )
}

/// The charts of this crate: f64 × f64 on a bitmap.
type Chart<'a, 'b> = ChartContext<
    'a,
    BitMapBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// The axes every figure draws: tick labels, the two axis titles, no minor grid.
fn draw_axes(chart: &mut Chart<'_, '_>, x_desc: &str, y_desc: &str) -> Result<(), String> {
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(|e| e.to_string())
}

/// The legend every figure draws, of the series given a label.
fn draw_legend<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    position: SeriesLabelPosition,
) -> Result<(), String> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .label_font(("sans-serif", 16))
        .draw()
        .map_err(|e| e.to_string())
}

/// A framed box of text lines with a bold heading in a corner of `root`
/// (`UpperLeft`, `UpperRight`, `LowerLeft` or `LowerRight`; others: lower right),
/// clear of the axis labels.
fn draw_text_box(
    root: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    heading: &str,
    lines: &[String],
    corner: SeriesLabelPosition,
) -> Result<(), String> {
    let (w, h) = root.dim_in_pixel();
    let (w, h) = (w as i32, h as i32);
    let line_h = 20;
    let longest = std::iter::once(heading)
        .chain(lines.iter().map(String::as_str))
        .map(|l| l.chars().count())
        .max()
        .unwrap_or(0) as i32;
    let box_w = 16 + longest * 9;
    let box_h = 12 + line_h * (lines.len() as i32 + 1);
    let (x0, y0) = match corner {
        SeriesLabelPosition::UpperLeft => (90, 60),
        SeriesLabelPosition::UpperRight => (w - box_w - 30, 60),
        SeriesLabelPosition::LowerLeft => (90, h - box_h - 80),
        _ => (w - box_w - 30, h - box_h - 80),
    };
    let err = |e: &dyn std::fmt::Display| e.to_string();
    root.draw(&Rectangle::new(
        [(x0, y0), (x0 + box_w, y0 + box_h)],
        WHITE.mix(0.9).filled(),
    ))
    .map_err(|e| err(&e))?;
    root.draw(&Rectangle::new(
        [(x0, y0), (x0 + box_w, y0 + box_h)],
        BLACK.mix(0.4).stroke_width(1),
    ))
    .map_err(|e| err(&e))?;
    root.draw(&Text::new(
        heading.to_string(),
        (x0 + 8, y0 + 6),
        ("sans-serif", 16).into_font().style(FontStyle::Bold),
    ))
    .map_err(|e| err(&e))?;
    for (i, l) in lines.iter().enumerate() {
        root.draw(&Text::new(
            l.clone(),
            (x0 + 8, y0 + 6 + line_h * (i as i32 + 1)),
            ("sans-serif", 15),
        ))
        .map_err(|e| err(&e))?;
    }
    Ok(())
}

/// The x-axis title of the maps drawn around an agent.
const MAP_X_DESC: &str = "x (m, from the view centre; equal aspect)";

fn draw_png(
    out: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend, plotters::coord::Shift>) -> Result<(), String>,
) -> Result<(), ReportError> {
    let png = out
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if !png {
        return Err(ReportError::Draw {
            path: out.display().to_string(),
            message: "figures are PNG: the output must end in .png".into(),
        });
    }
    // Said plainly here: the image encoder would report a missing folder as a
    // nested debug dump.
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty())
        && !dir.is_dir()
    {
        return Err(ReportError::Draw {
            path: out.display().to_string(),
            message: format!("the folder {} does not exist", dir.display()),
        });
    }
    register_fonts();
    // Drawn into a temporary PNG beside the output, then renamed: never a half-written figure.
    common::write_atomic_with(out, |tmp| {
        let root = BitMapBackend::new(tmp, size).into_drawing_area();
        root.fill(&WHITE)
            .map_err(|e| std::io::Error::other(e.to_string()))?;
        draw(&root).map_err(std::io::Error::other)?;
        root.present()
            .map_err(|e| std::io::Error::other(e.to_string()))
    })
    .map_err(|e| ReportError::Draw {
        path: out.display().to_string(),
        message: format!("{} failed: {}", e.action, e.source),
    })
}

/// How the domain scatter is labelled.
#[derive(Clone, Debug, Default)]
pub struct DomainLabels<'a> {
    /// Share of the variance along PC1 and PC2 (0–1), for the axis titles.
    pub explained: [f64; 2],
    /// The unseen (held-out) domains: their centres are drawn as squares.
    pub unseen: &'a [usize],
    /// Place splits: each domain's city or location, listed in a key; empty for
    /// geometry domains.
    pub names: &'a [String],
}

/// The 2-D PCA scatter coloured by domain ([`DOMAIN_COLOURS`]), each domain's
/// number at its centre (circle: seen, square: unseen), axes titled with the
/// explained variance, and a legend of the two markers. At most `max_points`
/// points are drawn (every n-th).
///
/// # Errors
/// The file cannot be written.
pub fn plot_domains(
    points: &[([f64; 2], usize)],
    centers: &[[f64; 2]],
    labels: &DomainLabels<'_>,
    out: &Path,
    max_points: usize,
) -> Result<(), ReportError> {
    let step = points.len().div_ceil(max_points.max(1)).max(1);
    let shown: Vec<([f64; 2], usize)> = points.iter().step_by(step).copied().collect();
    let (xr, yr) = bounds(&shown);
    draw_png(out, (1000, 1000), |root| {
        let mut chart = ChartBuilder::on(root)
            .margin(16)
            .caption(
                match labels.names.is_empty() {
                    true => format!(
                        "Road-geometry domains: {} scenarios in the PCA plane of 21 features",
                        points.len()
                    ),
                    false => format!(
                        "Domains by place: {} scenarios in the PCA plane of 21 road features",
                        points.len()
                    ),
                },
                ("sans-serif", 22),
            )
            .x_label_area_size(45)
            .y_label_area_size(55)
            .build_cartesian_2d(xr, yr)
            .map_err(|e| e.to_string())?;
        draw_axes(
            &mut chart,
            &format!("PC1 ({:.1}% of the variance)", 100.0 * labels.explained[0]),
            &format!("PC2 ({:.1}% of the variance)", 100.0 * labels.explained[1]),
        )?;
        chart
            .draw_series(
                shown
                    .iter()
                    .map(|(p, d)| Circle::new((p[0], p[1]), 2, colour(*d).filled())),
            )
            .map_err(|e| e.to_string())?;
        type Centre<'c> = (usize, &'c [f64; 2]);
        let (seen, unseen): (Vec<Centre<'_>>, Vec<Centre<'_>>) = centers
            .iter()
            .enumerate()
            .partition(|(d, _)| !labels.unseen.contains(d));
        chart
            .draw_series(
                seen.iter()
                    .map(|(_, c)| Circle::new((c[0], c[1]), 14, WHITE.filled())),
            )
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(
                seen.iter()
                    .map(|(_, c)| Circle::new((c[0], c[1]), 14, BLACK.stroke_width(2))),
            )
            .map_err(|e| e.to_string())?
            .label("seen domain (train / val)")
            .legend(|(x, y)| Circle::new((x + 10, y), 7, BLACK.stroke_width(2)));
        let sq = |c: &[f64; 2], style: ShapeStyle| {
            EmptyElement::at((c[0], c[1])) + Rectangle::new([(-14, -14), (14, 14)], style)
        };
        chart
            .draw_series(unseen.iter().map(|(_, c)| sq(c, WHITE.filled())))
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(unseen.iter().map(|(_, c)| sq(c, BLACK.stroke_width(3))))
            .map_err(|e| e.to_string())?
            .label("unseen domain (test)")
            .legend(|(x, y)| {
                Rectangle::new([(x + 3, y - 7), (x + 17, y + 7)], BLACK.stroke_width(2))
            });
        chart
            .draw_series(centers.iter().enumerate().map(|(d, c)| {
                EmptyElement::at((c[0], c[1]))
                    + Text::new(
                        d.to_string(),
                        (-5, -7),
                        ("sans-serif", 18).into_font().style(FontStyle::Bold),
                    )
            }))
            .map_err(|e| e.to_string())?;
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        if !labels.names.is_empty() {
            let key: Vec<String> = labels
                .names
                .iter()
                .enumerate()
                .map(|(d, n)| match labels.unseen.contains(&d) {
                    true => format!("{d}  {n} (unseen)"),
                    false => format!("{d}  {n}"),
                })
                .collect();
            draw_text_box(root, "domain  place", &key, SeriesLabelPosition::LowerLeft)?;
        }
        Ok(())
    })
}

/// The paper's Fig. 2: a `k × k` grid of PCA scatters; panel (row `a`, column
/// `b`) overlays domain `a` (its colour, on top) on domain `b`, the diagonal shows
/// one domain. All panels share the axes (PC1 across, PC2 up, the explained
/// variance in the title). Rows and columns are labelled with their domain number
/// in its colour; unseen domains carry a `*`. Returns the row labels drawn.
///
/// # Errors
/// The file cannot be written.
pub fn plot_overlap(
    points: &[([f64; 2], usize)],
    k: usize,
    labels: &DomainLabels<'_>,
    out: &Path,
    max_points_per_domain: usize,
) -> Result<Vec<String>, ReportError> {
    let (xr, yr) = bounds(points);
    let mut by_domain: Vec<Vec<[f64; 2]>> = vec![Vec::new(); k];
    for (p, d) in points {
        if *d < k {
            by_domain[*d].push(*p);
        }
    }
    for v in &mut by_domain {
        let step = v.len().div_ceil(max_points_per_domain.max(1)).max(1);
        *v = v.iter().step_by(step).copied().collect();
    }
    let names: Vec<String> = (0..k)
        .map(|d| {
            if labels.unseen.contains(&d) {
                format!("{d}*")
            } else {
                d.to_string()
            }
        })
        .collect();
    let title = format!(
        "Domain overlap: panel (row a, column b) draws domain a over domain b; * unseen. PC1 → ({:.0}%), PC2 ↑ ({:.0}%)",
        100.0 * labels.explained[0],
        100.0 * labels.explained[1]
    );
    draw_png(out, (1500, 1560), |root| {
        let err = |e: &dyn std::fmt::Display| e.to_string();
        let body = root
            .titled(&title, ("sans-serif", 21))
            .map_err(|e| err(&e))?;
        let (left, right) = body.split_horizontally(44);
        let (top, grid) = right.split_vertically(34);
        let (_, row_labels) = left.split_vertically(34);
        let font = |d: usize| {
            ("sans-serif", 20)
                .into_font()
                .style(FontStyle::Bold)
                .color(&colour(d))
        };
        for (d, cell) in top.split_evenly((1, k.max(1))).iter().enumerate().take(k) {
            let (w, h) = cell.dim_in_pixel();
            cell.draw(&Text::new(
                names[d].clone(),
                (w as i32 / 2 - 8, h as i32 / 2 - 10),
                font(d),
            ))
            .map_err(|e| err(&e))?;
        }
        for (d, cell) in row_labels
            .split_evenly((k.max(1), 1))
            .iter()
            .enumerate()
            .take(k)
        {
            let (w, h) = cell.dim_in_pixel();
            cell.draw(&Text::new(
                names[d].clone(),
                (w as i32 / 2 - 12, h as i32 / 2 - 10),
                font(d),
            ))
            .map_err(|e| err(&e))?;
        }
        let panels = grid.split_evenly((k.max(1), k.max(1)));
        for (idx, panel) in panels.iter().enumerate() {
            let (a, b) = (idx / k, idx % k);
            let mut chart = ChartBuilder::on(panel)
                .margin(3)
                .build_cartesian_2d(xr.clone(), yr.clone())
                .map_err(|e| err(&e))?;
            let (w, h) = panel.dim_in_pixel();
            panel
                .draw(&Rectangle::new(
                    [(0, 0), (w as i32 - 1, h as i32 - 1)],
                    RGBColor(200, 200, 200).stroke_width(1),
                ))
                .map_err(|e| err(&e))?;
            for &d in if a == b { vec![a] } else { vec![b, a] }.iter() {
                chart
                    .draw_series(
                        by_domain[d]
                            .iter()
                            .map(|p| Circle::new((p[0], p[1]), 1, colour(d).filled())),
                    )
                    .map_err(|e| err(&e))?;
            }
        }
        Ok(())
    })?;
    Ok(names)
}

/// Okabe–Ito vermilion: the first variant's predicted modes (e.g. Cartesian).
pub const VARIANT_A_COLOUR: RGBColor = RGBColor(213, 94, 0);
/// Okabe–Ito reddish purple: the second variant's predicted modes (e.g. Frenét+).
pub const VARIANT_B_COLOUR: RGBColor = RGBColor(204, 121, 167);
/// Okabe–Ito blue: the observed history in Fig. 5.
pub const HISTORY_COLOUR: RGBColor = RGBColor(0, 114, 178);
/// Okabe–Ito bluish green: the ground truth in Fig. 5.
pub const TRUTH_COLOUR: RGBColor = RGBColor(0, 158, 115);

/// Registers the embedded DejaVu Sans as plotters' `sans-serif`, once: figures
/// carry text without any system font.
fn register_fonts() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
        let _ = plotters::style::register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
    });
}

/// One variant of Fig. 5: its name (in the legend) and modes, city frame.
#[derive(Clone, Copy, Debug)]
pub struct Variant<'a> {
    /// Legend name, e.g. "Cartesian, minFDE 2.31 m".
    pub name: &'a str,
    /// Modes, `[K][pred]`, city frame.
    pub modes: &'a [Vec<Point2>],
    /// One probability per mode (opacity), if the model gives them.
    pub probabilities: Option<&'a [f64]>,
}

/// The paper's Fig. 5 with its own key: lanes (grey), observed history (blue
/// dots), ground truth (a wide translucent green band under the modes), and
/// every mode of two model variants (vermilion, reddish purple; opacity by
/// probability when there are probabilities), in
/// metres relative to the view centre at equal aspect. Returns the legend
/// entries drawn, in order.
///
/// # Errors
/// The file cannot be written.
pub fn plot_predictions(
    map: Option<&scene::LaneMap>,
    history: &[Point2],
    truth: &[Point2],
    variants: [Variant<'_>; 2],
    title: &str,
    out: &Path,
) -> Result<Vec<String>, ReportError> {
    let mut all: Vec<([f64; 2], usize)> = history
        .iter()
        .chain(truth)
        .map(|p| ([p.x, p.y], 0))
        .collect();
    for v in &variants {
        all.extend(v.modes.iter().flatten().map(|p| ([p.x, p.y], 0)));
    }
    let (xr, yr) = bounds(&all);
    let half = ((xr.end - xr.start).max(yr.end - yr.start) / 2.0 + 15.0).max(20.0);
    let (cx, cy) = ((xr.start + xr.end) / 2.0, (yr.start + yr.end) / 2.0);
    let rel = |p: &Point2| (p.x - cx, p.y - cy);
    let mut legend = vec![
        "lanes".to_string(),
        "observed history".to_string(),
        "ground truth".to_string(),
    ];
    legend.extend(variants.iter().map(|v| v.name.to_string()));
    let entries = legend.clone();
    draw_png(out, (1000, 1060), |root| {
        let mut chart = ChartBuilder::on(root)
            .margin(16)
            .caption(title, ("sans-serif", 22))
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(-half..half, -half..half)
            .map_err(|e| e.to_string())?;
        draw_axes(&mut chart, MAP_X_DESC, "y (m)")?;
        if let Some(map) = map {
            let mut first = true;
            for (i, _) in map.lanes_within(Point2::new(cx, cy), half * 1.5) {
                let line: Vec<(f64, f64)> = map.lane(i).centerline.iter().map(rel).collect();
                let series = chart
                    .draw_series(LineSeries::new(line, LANE_COLOUR.stroke_width(2)))
                    .map_err(|e| e.to_string())?;
                if std::mem::take(&mut first) {
                    series.label(entries[0].as_str()).legend(|(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], LANE_COLOUR.stroke_width(3))
                    });
                }
            }
        }
        chart
            .draw_series(
                history
                    .iter()
                    .map(|p| Circle::new(rel(p), 4, HISTORY_COLOUR.filled())),
            )
            .map_err(|e| e.to_string())?
            .label(entries[1].as_str())
            .legend(|(x, y)| Circle::new((x + 10, y), 4, HISTORY_COLOUR.filled()));
        // The ground truth is a wide translucent band under the modes: drawn on
        // top, it hid every mode that follows it closely.
        let band = TRUTH_COLOUR.mix(0.45).stroke_width(10);
        let line: Vec<(f64, f64)> = truth.iter().map(rel).collect();
        chart
            .draw_series(LineSeries::new(line, band))
            .map_err(|e| e.to_string())?
            .label(entries[2].as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], band));
        for (k, (v, colour)) in variants
            .iter()
            .zip([VARIANT_A_COLOUR, VARIANT_B_COLOUR])
            .enumerate()
        {
            let top = v.probabilities.and_then(|p| {
                p.iter()
                    .copied()
                    .fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.max(x))))
            });
            for (j, m) in v.modes.iter().enumerate() {
                let alpha = match (v.probabilities, top) {
                    (Some(p), Some(t)) if t > 0.0 => {
                        (0.25 + 0.75 * p.get(j).copied().unwrap_or(0.0) / t).min(1.0)
                    }
                    _ => 0.9,
                };
                let line: Vec<(f64, f64)> = m.iter().map(rel).collect();
                let style = colour.mix(alpha).stroke_width(3);
                let series = chart
                    .draw_series(LineSeries::new(line, style))
                    .map_err(|e| e.to_string())?;
                if j == 0 {
                    series.label(entries[3 + k].as_str()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
                    });
                }
            }
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        Ok(())
    })?;
    Ok(legend)
}

/// A blue → white → red colour for `v` in [−1, 1].
fn diverging(v: f64) -> RGBColor {
    let v = v.clamp(-1.0, 1.0);
    let t = |a: f64| (255.0 * a).round() as u8;
    if v < 0.0 {
        RGBColor(t(1.0 + v), t(1.0 + v), 255)
    } else {
        RGBColor(255, t(1.0 - v), t(1.0 - v))
    }
}

/// A white → dark blue colour for `v` in [0, 1].
fn sequential(v: f64) -> RGBColor {
    let v = v.clamp(0.0, 1.0);
    let t = |a: f64| (255.0 * a).round() as u8;
    RGBColor(t(1.0 - 0.9 * v), t(1.0 - 0.7 * v), t(1.0 - 0.3 * v))
}

/// A horizontal colour bar on `area`: `colour(v)` for `v` across `range`, tick
/// labels, and `desc` (with its unit) below.
fn draw_colour_bar(
    area: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    range: std::ops::Range<f64>,
    colour: impl Fn(f64) -> RGBColor,
    desc: &str,
) -> Result<(), String> {
    let mut chart = ChartBuilder::on(area)
        .margin_left(50)
        .margin_right(30)
        .margin_top(4)
        .x_label_area_size(44)
        .build_cartesian_2d(range.clone(), 0.0..1.0)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .disable_mesh()
        .y_labels(0)
        .x_labels(5)
        .x_desc(desc)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .draw()
        .map_err(|e| e.to_string())?;
    let n = 120;
    let width = (range.end - range.start) / f64::from(n);
    chart
        .draw_series((0..n).map(|i| {
            let v0 = range.start + width * f64::from(i);
            Rectangle::new(
                [(v0, 0.0), (v0 + width, 1.0)],
                colour(v0 + width / 2.0).filled(),
            )
        }))
        .map_err(|e| e.to_string())?;
    Ok(())
}

/// The paper's Fig. 6, three panels left to right, for predicted points on a grid
/// of ±`half_m` around a ground-truth point (green) at arc length `s_m` on `path`
/// (black): the Frenét-frame error `|(Δs, Δd)|`, the Cartesian error `|Δx, Δy|`
/// (both white = 0 → dark blue = `half_m`), and their difference (blue: the Frenét
/// error is smaller, red: larger; full colour at ±`half_m` / 4). Each panel has
/// axes in metres from the ground-truth point (equal aspect) and a colour bar in
/// metres. Returns the largest |difference| on the grid, metres.
///
/// # Errors
/// The file cannot be written, or the path rejects the point.
pub fn plot_error_contours(
    path: &frenet::ReferencePath,
    s_m: f64,
    half_m: f64,
    out: &Path,
) -> Result<f64, ReportError> {
    let err = |e: frenet::FrenetError| ReportError::Draw {
        path: out.display().to_string(),
        message: e.to_string(),
    };
    let g = path.to_cartesian(s_m, 0.0).map_err(err)?;
    let n = 80usize;
    let cell = 2.0 * half_m / n as f64;
    let mut grid = Vec::with_capacity(n * n);
    let mut max_diff: f64 = 0.0;
    for i in 0..n {
        for j in 0..n {
            let p = Point2::new(
                -half_m + (j as f64 + 0.5) * cell,
                -half_m + (i as f64 + 0.5) * cell,
            );
            let f = path
                .to_frenet(Point2::new(g.x + p.x, g.y + p.y))
                .map_err(err)?;
            let e_frenet = (f.s - s_m).hypot(f.d);
            let e_cart = p.x.hypot(p.y);
            max_diff = max_diff.max((e_frenet - e_cart).abs());
            grid.push((p, e_frenet, e_cart));
        }
    }
    let line: Vec<(f64, f64)> = path
        .vertices()
        .iter()
        .map(|p| (p.x - g.x, p.y - g.y))
        .collect();
    let diff_scale = half_m / 4.0;
    let titles = [
        "Frenét error |(Δs, Δd)|",
        "Cartesian error |(Δx, Δy)|",
        "Frenét − Cartesian error",
    ];
    let bars = [
        "Frenét error (m)",
        "Cartesian error (m)",
        "difference (m): blue, the Frenét error is smaller",
    ];
    draw_png(out, (1500, 640), |root| {
        let body = root
            .titled(
                &format!(
                    "Fig. 6: error of a predicted point around a ground-truth point (green) on {} (black)",
                    match path_radius_m(path, s_m) {
                        r if r.is_finite() && r < 1e4 => format!("a bend of radius {r:.0} m"),
                        _ => "a straight path".to_string(),
                    }
                ),
                ("sans-serif", 20),
            )
            .map_err(|e| e.to_string())?;
        let panels = body.split_evenly((1, 3));
        for (k, panel) in panels.iter().enumerate() {
            let (plot, bar) = panel.split_vertically(panel.dim_in_pixel().1 - 96);
            let mut chart = ChartBuilder::on(&plot)
                .margin(8)
                .caption(titles[k], ("sans-serif", 18))
                .x_label_area_size(40)
                .y_label_area_size(50)
                .build_cartesian_2d(-half_m..half_m, -half_m..half_m)
                .map_err(|e| e.to_string())?;
            draw_axes(&mut chart, "x (m, equal aspect)", "y (m)")?;
            chart
                .draw_series(grid.iter().map(|(p, ef, ec)| {
                    let colour = match k {
                        0 => sequential(ef / half_m),
                        1 => sequential(ec / half_m),
                        _ => diverging((ef - ec) / diff_scale),
                    };
                    Rectangle::new(
                        [
                            (p.x - cell / 2.0, p.y - cell / 2.0),
                            (p.x + cell / 2.0, p.y + cell / 2.0),
                        ],
                        colour.filled(),
                    )
                }))
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(LineSeries::new(line.clone(), BLACK.stroke_width(2)))
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(std::iter::once(Circle::new(
                    (0.0, 0.0),
                    5,
                    TRUTH_COLOUR.filled(),
                )))
                .map_err(|e| e.to_string())?;
            if k < 2 {
                draw_colour_bar(&bar, 0.0..half_m, |v| sequential(v / half_m), bars[k])?;
            } else {
                draw_colour_bar(
                    &bar,
                    -diff_scale..diff_scale,
                    |v| diverging(v / diff_scale),
                    bars[k],
                )?;
            }
        }
        Ok(())
    })?;
    Ok(max_diff)
}

/// The radius of curvature of `path` near arc length `s_m`, metres (from three
/// points 1 m apart; infinite on a straight).
fn path_radius_m(path: &frenet::ReferencePath, s_m: f64) -> f64 {
    let at = |s: f64| path.to_cartesian(s.clamp(0.0, path.length_m()), 0.0).ok();
    let (Some(a), Some(b), Some(c)) = (at(s_m - 1.0), at(s_m), at(s_m + 1.0)) else {
        return f64::INFINITY;
    };
    let cross = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
    if cross.abs() < 1e-12 {
        return f64::INFINITY;
    }
    a.distance(b) * b.distance(c) * c.distance(a) / (2.0 * cross.abs())
}
