//! Plot helpers. Text is rendered by pure-Rust font code (plotters' `ab_glyph`) from the
//! bundled DejaVu Sans font, so no system font library is needed.

use std::sync::Once;

/// The bundled regular font (DejaVu Sans, Bitstream Vera licence; see `assets/fonts/`).
pub static FONT_REGULAR: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
/// The bundled bold font.
pub static FONT_BOLD: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans-Bold.ttf");

/// Family name under which the bundled font is registered; use it in text styles.
pub const FONT: &str = "sans-serif";

static INIT: Once = Once::new();

/// Registers the bundled font with plotters (idempotent, thread-safe). Call before drawing.
pub fn init_fonts() {
    INIT.call_once(|| {
        use plotters::style::{register_font, FontStyle};
        // The bundled files are valid TrueType fonts; a failure here is a build defect.
        for family in [FONT, "serif", "monospace"] {
            register_font(family, FontStyle::Normal, FONT_REGULAR)
                .unwrap_or_else(|_| panic!("bundled font DejaVuSans.ttf is invalid"));
            register_font(family, FontStyle::Bold, FONT_BOLD)
                .unwrap_or_else(|_| panic!("bundled font DejaVuSans-Bold.ttf is invalid"));
        }
    });
}

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

/// Error text of a plotters call (drawing functions return `Result<_, String>`).
pub(crate) fn draw_err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// The chart of a two-pair map, in metres on both axes.
pub(crate) type PairChart<'a, DB> =
    ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Draws the heat map of a value over the starts (a1, a2) of two pairs: one square cell of
/// side `step` per finite `(a1, a2, value)` (infeasible or failed layouts stay blank),
/// Viridis colours, axes labelled in m, and beside it (`bar`) a colour bar labelled
/// `value_label` with ticks from `tick`. Returns the map's chart for markers and notes.
pub(crate) fn pair_heat_map<'a, DB: DrawingBackend + 'a>(
    main: &'a DrawingArea<DB, Shift>,
    bar: &DrawingArea<DB, Shift>,
    cells: &[(f64, f64, f64)],
    step: f64,
    a_max: f64,
    value_label: &str,
    tick: &dyn Fn(f64, f64, f64) -> String,
) -> std::result::Result<PairChart<'a, DB>, String> {
    let (mut lo, mut hi) = cells
        .iter()
        .filter(|c| c.2.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), c| {
            (l.min(c.2), h.max(c.2))
        });
    if !lo.is_finite() {
        (lo, hi) = (0.0, 1.0);
    }
    if hi - lo <= 1e-12 * hi.abs().max(lo.abs()) {
        hi = lo + 1e-3 * lo.abs().max(f64::MIN_POSITIVE);
    }
    let colour = |v: f64| ViridisRGB::get_color_normalized(v, lo, hi);
    let h = step / 2.0;
    let mut chart = ChartBuilder::on(main)
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(-h..a_max + h, -h..a_max + h)
        .map_err(draw_err)?;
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
        .map_err(draw_err)?;
    chart
        .draw_series(
            cells
                .iter()
                .filter(|c| c.2.is_finite())
                .map(|&(a1, a2, v)| {
                    Rectangle::new([(a1 - h, a2 - h), (a1 + h, a2 + h)], colour(v).filled())
                }),
        )
        .map_err(draw_err)?;
    let mut cb = ChartBuilder::on(bar)
        .margin_top(15)
        .margin_bottom(65)
        .margin_right(10)
        .y_label_area_size(0)
        .right_y_label_area_size(100)
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(draw_err)?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(value_label)
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 16))
        .y_label_formatter(&|v| tick(*v, lo, hi))
        .draw()
        .map_err(draw_err)?;
    let n = 200;
    cb.draw_series((0..n).map(|i| {
        let y0 = lo + (hi - lo) * i as f64 / n as f64;
        let y1 = lo + (hi - lo) * (i + 1) as f64 / n as f64;
        Rectangle::new([(0.0, y0), (1.0, y1)], colour(0.5 * (y0 + y1)).filled())
    }))
    .map_err(draw_err)?;
    Ok(chart)
}
