//! The domain figures: the PCA scatter of the domains and the paper's Fig. 2,
//! the grid of pairwise overlaps.

use std::path::Path;

use plotters::prelude::*;

use crate::ReportError;
use crate::chart::{bounds, draw_axes, draw_legend, draw_png, draw_text_box};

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
