//! The per-domain bar chart: minFDE per domain for every (model, frame), seen
//! and unseen domains apart. Readers look at it before Table II.

use std::path::Path;

use eval::TableRow;
use plotters::prelude::*;

use crate::ReportError;
use crate::chart::draw_png;

/// Okabe–Ito colours of the frames, by frame name: Cartesian vermilion,
/// Frenét+ reddish purple, argo-nt sky blue. Other frames get [`frame_colour`]'s
/// fallbacks.
pub const FRAME_COLOURS: [(&str, RGBColor); 3] = [
    ("cartesian", RGBColor(213, 94, 0)),
    ("frenet", RGBColor(204, 121, 167)),
    ("argo-nt", RGBColor(86, 180, 233)),
];

/// The colour of a frame's bars: [`FRAME_COLOURS`], else the remaining
/// Okabe–Ito colours (orange, blue, yellow, bluish green) in order of `index`.
pub fn frame_colour(frame: &str, index: usize) -> RGBColor {
    const MORE: [RGBColor; 4] = [
        RGBColor(230, 159, 0),
        RGBColor(0, 114, 178),
        RGBColor(240, 228, 66),
        RGBColor(0, 158, 115),
    ];
    FRAME_COLOURS
        .iter()
        .find(|(name, _)| *name == frame)
        .map_or(MORE[index % MORE.len()], |(_, c)| *c)
}

/// The legend name of a frame.
fn frame_label(frame: &str) -> String {
    match frame {
        "cartesian" => "Cartesian".into(),
        "frenet" => "Frenét+".into(),
        "argo-nt" => "argo-nt (Argoverse +map)".into(),
        "frenet-shared" => "Frenét+ shared lanes".into(),
        "frenet-routes" => "Frenét+ routes (learned)".into(),
        other => other.into(),
    }
}

/// Bars of minFDE at K = `rows[0].k` per domain, one panel per model (in row
/// order), one bar per frame (colours [`frame_colour`]) with its value on top.
/// Seen domains come first; the unseen ones follow on a grey background. One key
/// under the title names the frames. Returns the key's entries (frames, in order).
///
/// # Errors
/// No rows, or the file cannot be written.
pub fn plot_domain_bars(
    rows: &[TableRow],
    unseen: &[usize],
    out: &Path,
) -> Result<Vec<String>, ReportError> {
    let no_rows = || ReportError::Draw {
        path: out.display().to_string(),
        message: "no Table II rows to draw".into(),
    };
    let k = rows.first().ok_or_else(no_rows)?.k;
    let mut models: Vec<&str> = Vec::new();
    let mut frames: Vec<&str> = Vec::new();
    let mut domains: Vec<usize> = Vec::new();
    for r in rows {
        if !models.contains(&r.model.as_str()) {
            models.push(&r.model);
        }
        if !frames.contains(&r.frame.as_str()) {
            frames.push(&r.frame);
        }
        for &d in r.per_domain.keys() {
            if !domains.contains(&d) {
                domains.push(d);
            }
        }
    }
    domains.sort_by_key(|d| (unseen.contains(d), *d));
    let n_seen = domains.iter().filter(|d| !unseen.contains(d)).count();
    // Slot of each domain on the x axis: seen at 0.., a half-slot gap, unseen.
    let slot = |i: usize| i as f64 + if i >= n_seen { 0.5 } else { 0.0 };
    let x_end = slot(domains.len().max(1) - 1) + 1.0;
    let legend: Vec<String> = frames.iter().map(|f| frame_label(f)).collect();
    let panel_h = 330u32;
    let height = 100 + panel_h * models.len() as u32;
    draw_png(out, (1200, height), |root| {
        let err = |e: &dyn std::fmt::Display| e.to_string();
        let body = root
            .titled(
                &format!("minFDE (K = {k}) per domain: seen domains, then unseen (grey)"),
                ("sans-serif", 22),
            )
            .map_err(|e| err(&e))?;
        // One horizontal key under the title, clear of every bar.
        let (key, body) = body.split_vertically(30);
        let key_font = ("sans-serif", 16).into_font();
        let mut x = 400 - 60 * frames.len() as i32;
        for (fi, (frame, name)) in frames.iter().zip(&legend).enumerate() {
            key.draw(&Rectangle::new(
                [(x, 8), (x + 18, 24)],
                frame_colour(frame, fi).filled(),
            ))
            .map_err(|e| err(&e))?;
            key.draw(&Text::new(name.clone(), (x + 24, 7), key_font.clone()))
                .map_err(|e| err(&e))?;
            x += 44 + 9 * name.chars().count() as i32;
        }
        let panels = body.split_evenly((models.len(), 1));
        let domains = &domains;
        for (panel, model) in panels.iter().zip(&models) {
            let bars: Vec<(usize, usize, f64)> = rows
                .iter()
                .filter(|r| r.model == *model)
                .flat_map(|r| {
                    let f = frames.iter().position(|f| *f == r.frame).unwrap_or(0);
                    r.per_domain.iter().filter_map(move |(d, s)| {
                        Some((domains.iter().position(|x| x == d)?, f, s.min_fde))
                    })
                })
                .collect();
            let top = bars.iter().map(|b| b.2).fold(0.0f64, f64::max).max(0.1) * 1.18;
            let mut chart = ChartBuilder::on(panel)
                .margin(10)
                .margin_right(20)
                .caption(*model, ("sans-serif", 19))
                .x_label_area_size(40)
                .y_label_area_size(60)
                .build_cartesian_2d(0.0..x_end, 0.0..top)
                .map_err(|e| err(&e))?;
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_labels(0)
                .y_desc("minFDE (m)")
                .x_desc("domain")
                .label_style(("sans-serif", 15))
                .axis_desc_style(("sans-serif", 17))
                .light_line_style(WHITE.mix(0.0))
                .draw()
                .map_err(|e| err(&e))?;
            if n_seen < domains.len() {
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(slot(n_seen) - 0.1, 0.0), (x_end, top)],
                        RGBColor(235, 235, 235).filled(),
                    )))
                    .map_err(|e| err(&e))?;
            }
            let width = 0.84 / frames.len().max(1) as f64;
            for (fi, frame) in frames.iter().enumerate() {
                let c = frame_colour(frame, fi);
                chart
                    .draw_series(bars.iter().filter(|b| b.1 == fi).map(|&(d, f, v)| {
                        let x0 = slot(d) + 0.08 + width * f as f64;
                        Rectangle::new([(x0, 0.0), (x0 + width * 0.92, v)], c.filled())
                    }))
                    .map_err(|e| err(&e))?;
            }
            // Four frames make the bars narrow: a smaller value keeps apart.
            let value_px: i32 = if frames.len() > 3 { 9 } else { 11 };
            let value_font = ("sans-serif", value_px).into_font();
            chart
                .draw_series(bars.iter().map(|&(d, f, v)| {
                    let x = slot(d) + 0.08 + width * (f as f64 + 0.46);
                    EmptyElement::at((x, v))
                        + Text::new(format!("{v:.2}"), (-value_px, -13), value_font.clone())
                }))
                .map_err(|e| err(&e))?;
            // Domain numbers under the slots, in pixels below the plotting area.
            let label_font = ("sans-serif", 16).into_font().style(FontStyle::Bold);
            for (i, d) in domains.iter().enumerate() {
                let (x, y) = chart.backend_coord(&(slot(i) + 0.5, 0.0));
                let text = if unseen.contains(d) {
                    format!("{d} unseen")
                } else {
                    d.to_string()
                };
                let shift = 4 * text.chars().count() as i32;
                root.draw(&Text::new(text, (x - shift, y + 6), label_font.clone()))
                    .map_err(|e| err(&e))?;
            }
        }
        Ok(())
    })?;
    Ok(legend)
}
