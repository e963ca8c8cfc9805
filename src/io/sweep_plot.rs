//! Plots of a placement sweep (SPEC §8).
//!
//! - One pair: `sweep.png`, one panel per frequency column f_k against the pair start a,
//!   with the bare-beam frequency f_k⁰ dashed and the local maxima marked (filled: interior,
//!   open: end point).
//! - Two pairs: `sweep_<col>.png` per frequency column, a heat map over (a1, a2) with a
//!   colour bar in Hz; the infeasible region (a2 < a1 + L_p + gap) and failed candidates
//!   stay blank; the best layout of that column is marked.
//!
//! Files are written atomically (temporary file, then rename); SVG copies on request.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::plot::{init_fonts, FONT};
use crate::error::{Error, Result};
use crate::placement::{is_frequency_column, MaximumKind, SweepReport, SweepTable};

const LINE_COLOURS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

/// Draws the plots of a sweep into `out_dir` (PNG; also SVG if `svg`) and returns the
/// files written. Sweeps of three or more pairs have no plot (empty list).
pub fn plot_sweep(
    table: &SweepTable,
    report: &SweepReport,
    out_dir: &Path,
    svg: bool,
) -> Result<Vec<PathBuf>> {
    init_fonts();
    let freq: Vec<(usize, String)> = table
        .columns
        .iter()
        .enumerate()
        .filter(|(_, c)| is_frequency_column(c))
        .map(|(i, c)| (i, c.clone()))
        .collect();
    let mut files = Vec::new();
    let exts: &[&str] = if svg { &["png", "svg"] } else { &["png"] };
    match table.pairs {
        1 if !freq.is_empty() => {
            let (w, h) = (1000u32, 60 + 330 * freq.len() as u32);
            for ext in exts {
                let path = out_dir.join(format!("sweep.{ext}"));
                render(&path, (w, h), Figure::OnePair(table, report, &freq))?;
                files.push(path);
            }
        }
        2 => {
            for (c, name) in &freq {
                let stem = name.trim_end_matches("_hz");
                for ext in exts {
                    let path = out_dir.join(format!("sweep_{stem}.{ext}"));
                    render(&path, (900, 760), Figure::Map(table, report, *c, name))?;
                    files.push(path);
                }
            }
        }
        _ => {}
    }
    Ok(files)
}

type DrawResult = std::result::Result<(), String>;

/// What to draw (dispatched to any backend).
enum Figure<'a> {
    OnePair(&'a SweepTable, &'a SweepReport, &'a [(usize, String)]),
    Map(&'a SweepTable, &'a SweepReport, usize, &'a str),
}

impl Figure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> DrawResult {
        match *self {
            Figure::OnePair(t, r, f) => one_pair(root, t, r, f),
            Figure::Map(t, r, c, n) => heat_map(root, t, r, c, n),
        }
    }
}

/// Renders to a temporary file with the same extension, then renames it into place.
fn render(path: &Path, size: (u32, u32), figure: Figure<'_>) -> Result<()> {
    let tmp = crate::placement::temp_path(path);
    let is_svg = path.extension().is_some_and(|e| e == "svg");
    let drawn = if is_svg {
        figure.draw(SVGBackend::new(&tmp, size).into_drawing_area())
    } else {
        figure.draw(BitMapBackend::new(&tmp, size).into_drawing_area())
    };
    drawn.map_err(|reason| Error::Plot {
        path: path.to_path_buf(),
        reason,
    })?;
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

fn one_pair<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    table: &SweepTable,
    report: &SweepReport,
    freq: &[(usize, String)],
) -> DrawResult {
    root.fill(&WHITE).map_err(err)?;
    let title = format!(
        "{}: natural frequencies against the position of one PZT pair (step {} mm)",
        report.study,
        report.grid.step_m * 1e3
    );
    let root = root.titled(&title, (FONT, 22).into_font()).map_err(err)?;
    let panels = root.split_evenly((freq.len(), 1));
    let a: Vec<f64> = (0..table.rows()).map(|r| table.start(r)[0]).collect();
    let (a_lo, a_hi) = (
        a.first().copied().unwrap_or(0.0),
        a.last().copied().unwrap_or(1.0),
    );
    for (p, ((c, name), panel)) in freq.iter().zip(&panels).enumerate() {
        let k = name.trim_start_matches('f').trim_end_matches("_hz");
        let colour = LINE_COLOURS[p % LINE_COLOURS.len()];
        let f: Vec<f64> = (0..table.rows()).map(|r| table.value(r, *c)).collect();
        let bare = report.baseline.get(name).copied();
        let (mut lo, mut hi) = f
            .iter()
            .chain(bare.iter())
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
                (l.min(v), h.max(v))
            });
        if !lo.is_finite() {
            (lo, hi) = (0.0, 1.0);
        }
        let pad = 0.08 * (hi - lo).max(1e-9 * hi.abs().max(1.0));
        let mut chart = ChartBuilder::on(panel)
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(a_lo..a_hi.max(a_lo + 1e-9), (lo - pad)..(hi + pad))
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("pair start a (m)")
            .y_desc("frequency (Hz)")
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .x_label_formatter(&|v| format!("{v:.2}"))
            .y_label_formatter(&|v| format!("{v:.1}"))
            .draw()
            .map_err(err)?;
        // Split the line at failed candidates.
        let mut segment = Vec::new();
        let mut first = true;
        for (x, y) in a
            .iter()
            .zip(&f)
            .chain(std::iter::once((&f64::NAN, &f64::NAN)))
        {
            if y.is_finite() {
                segment.push((*x, *y));
                continue;
            }
            if !segment.is_empty() {
                let s = chart
                    .draw_series(LineSeries::new(segment.drain(..), colour.stroke_width(2)))
                    .map_err(err)?;
                if first {
                    s.label(format!("f{k} with the pair at a"))
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                        });
                    first = false;
                }
            }
        }
        if let Some(f0) = bare {
            chart
                .draw_series(DashedLineSeries::new(
                    [(a_lo, f0), (a_hi, f0)],
                    8,
                    5,
                    BLACK.stroke_width(1),
                ))
                .map_err(err)?
                .label(format!("bare beam f{k}⁰ = {f0:.3} Hz"))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
        }
        if let Some(maxima) = report
            .local_maxima_detail
            .as_ref()
            .and_then(|m| m.get(name))
        {
            let interior: Vec<(f64, f64)> = maxima
                .iter()
                .filter(|m| m.kind == MaximumKind::Interior)
                .map(|m| (m.a_m, m.value))
                .collect();
            let ends: Vec<(f64, f64)> = maxima
                .iter()
                .filter(|m| m.kind == MaximumKind::End)
                .map(|m| (m.a_m, m.value))
                .collect();
            if !interior.is_empty() {
                chart
                    .draw_series(interior.iter().map(|&p| Circle::new(p, 6, BLACK.filled())))
                    .map_err(err)?
                    .label("local maximum (interior)")
                    .legend(|(x, y)| Circle::new((x + 10, y), 5, BLACK.filled()));
            }
            if !ends.is_empty() {
                chart
                    .draw_series(
                        ends.iter()
                            .map(|&p| Circle::new(p, 6, BLACK.stroke_width(2))),
                    )
                    .map_err(err)?
                    .label("local maximum (end point)")
                    .legend(|(x, y)| Circle::new((x + 10, y), 5, BLACK.stroke_width(2)));
            }
            for m in maxima {
                chart
                    .draw_series(std::iter::once(
                        EmptyElement::at((m.a_m, m.value))
                            + Text::new(format!("{:.3} m", m.a_m), (-48, -24), (FONT, 14)),
                    ))
                    .map_err(err)?;
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT, 15))
            .draw()
            .map_err(err)?;
    }
    root.present().map_err(err)
}

fn heat_map<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    table: &SweepTable,
    report: &SweepReport,
    c: usize,
    name: &str,
) -> DrawResult {
    root.fill(&WHITE).map_err(err)?;
    let k = name.trim_start_matches('f').trim_end_matches("_hz");
    let title = format!(
        "{}: f{k} (Hz) over the starts of two PZT pairs",
        report.study
    );
    let root = root.titled(&title, (FONT, 22).into_font()).map_err(err)?;
    let (main, bar) = root.split_horizontally(760);
    let step = report.grid.step_m;
    let a_max = (report.grid.points.max(1) - 1) as f64 * step;
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for r in 0..table.rows() {
        let v = table.value(r, c);
        if v.is_finite() {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if !lo.is_finite() {
        (lo, hi) = (0.0, 1.0);
    }
    if hi - lo <= 1e-12 * hi.abs().max(1.0) {
        hi = lo + 1e-9 * lo.abs().max(1.0);
    }
    let colour = |v: f64| ViridisRGB::get_color_normalized(v, lo, hi);
    let h = step / 2.0;
    let mut chart = ChartBuilder::on(&main)
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(-h..a_max + h, -h..a_max + h)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("start of pair 1, a1 (m)")
        .y_desc("start of pair 2, a2 (m)")
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 17))
        .x_label_formatter(&|v| format!("{v:.2}"))
        .y_label_formatter(&|v| format!("{v:.2}"))
        .draw()
        .map_err(err)?;
    chart
        .draw_series((0..table.rows()).filter_map(|r| {
            let v = table.value(r, c);
            let a = table.start(r);
            v.is_finite().then(|| {
                Rectangle::new(
                    [(a[0] - h, a[1] - h), (a[0] + h, a[1] + h)],
                    colour(v).filled(),
                )
            })
        }))
        .map_err(err)?;
    if let Some(best) = report.best.get(name) {
        let p = (best.placement[0], best.placement[1]);
        chart
            .draw_series([
                Cross::new(p, 9, WHITE.stroke_width(5)),
                Cross::new(p, 8, RED.stroke_width(3)),
            ])
            .map_err(err)?;
        let label = format!(
            "best: a = ({:.3}, {:.3}) m, f{k} = {:.3} Hz",
            p.0, p.1, best.value
        );
        chart
            .draw_series(std::iter::once(Text::new(
                label,
                (0.42 * a_max, 0.12 * a_max),
                (FONT, 16).into_font().color(&BLACK),
            )))
            .map_err(err)?;
        chart
            .draw_series(std::iter::once(Text::new(
                "blank: pairs overlap (infeasible) or evaluation failed".to_string(),
                (0.42 * a_max, 0.06 * a_max),
                (FONT, 14).into_font().color(&BLACK),
            )))
            .map_err(err)?;
    }

    // Colour bar.
    let mut cb = ChartBuilder::on(&bar)
        .margin_top(15)
        .margin_bottom(65)
        .margin_right(10)
        .y_label_area_size(0)
        .right_y_label_area_size(70)
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(err)?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(format!("f{k} (Hz)"))
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 16))
        .y_label_formatter(&|v| format!("{v:.2}"))
        .draw()
        .map_err(err)?;
    let n = 200;
    cb.draw_series((0..n).map(|i| {
        let y0 = lo + (hi - lo) * i as f64 / n as f64;
        let y1 = lo + (hi - lo) * (i + 1) as f64 / n as f64;
        Rectangle::new([(0.0, y0), (1.0, y1)], colour(0.5 * (y0 + y1)).filled())
    }))
    .map_err(err)?;
    root.present().map_err(err)
}
