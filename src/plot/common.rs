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
    draw_colour_bar(
        bar,
        &ColourBar {
            range: (lo, hi),
            label: value_label,
            margins: (15, 65, 10),
            label_area: 100,
            fonts: (14, 16),
        },
        &|v| tick(v, lo, hi),
        &colour,
    )?;
    Ok(chart)
}

/// Line colours of the plots (a colour-blind-safe "tab10" subset), in order of use.
pub(crate) const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

/// Draws the legend of `chart`'s labelled series at `position`: white, slightly
/// translucent box with a black border, text of `size` px.
pub(crate) fn draw_legend<'a, DB, CT>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
    size: u32,
) -> std::result::Result<(), String>
where
    DB: DrawingBackend + 'a,
    CT: plotters::coord::CoordTranslate,
{
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.88))
        .border_style(BLACK)
        .label_font((FONT, size))
        .draw()
        .map_err(draw_err)
}

/// Tick label of a value axis spanning `lo..hi`: fixed point for moderate magnitudes, else
/// exponent form, with as many digits as the span needs.
pub(crate) fn tick_text(v: f64, lo: f64, hi: f64) -> String {
    let m = lo.abs().max(hi.abs());
    if (1e-2..1e5).contains(&m) {
        let span = (hi - lo).abs().max(1e-300);
        let digits = (2.0 - span.log10().floor()).clamp(0.0, 6.0) as usize;
        format!("{v:.digits$}")
    } else {
        // Enough mantissa digits to tell ticks a fraction of the span apart.
        let span = (hi - lo).abs().max(1e-300 * m.max(1e-300));
        let digits = ((m / span).log10().ceil() + 1.0).clamp(2.0, 6.0) as usize;
        format!("{v:.digits$e}")
    }
}

/// What a drawing function returns: plotters' errors as text.
pub(crate) type DrawResult = std::result::Result<(), String>;

/// Draws a `size` PNG with `draw` and writes it to `path` atomically (temporary file
/// beside it, then rename); the bundled fonts are registered first.
pub(crate) fn render_png<F>(
    path: &std::path::Path,
    size: (u32, u32),
    draw: F,
) -> crate::error::Result<()>
where
    F: Fn(DrawingArea<BitMapBackend<'_>, Shift>) -> DrawResult,
{
    init_fonts();
    crate::output::write_atomic_with(path, |tmp| {
        draw(BitMapBackend::new(tmp, size).into_drawing_area()).map_err(|reason| {
            crate::error::Error::Plot {
                path: path.to_path_buf(),
                reason,
            }
        })
    })
}

/// Layout of a vertical colour bar ([`draw_colour_bar`]).
pub(crate) struct ColourBar<'a> {
    /// Value range `(lo, hi)` from bottom to top.
    pub range: (f64, f64),
    /// Axis label (with the unit).
    pub label: &'a str,
    /// Margins `(top, bottom, right)` in px, to line the bar up with its chart.
    pub margins: (u32, u32, u32),
    /// Width of the tick-label area right of the bar (px).
    pub label_area: u32,
    /// Font sizes `(ticks, label)` in px.
    pub fonts: (u32, u32),
}

/// Draws a vertical colour bar filling `area`: 200 bands coloured by `colour` over
/// `bar.range`, ticks labelled by `tick`.
pub(crate) fn draw_colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    bar: &ColourBar<'_>,
    tick: &dyn Fn(f64) -> String,
    colour: &dyn Fn(f64) -> RGBColor,
) -> DrawResult {
    let (lo, hi) = bar.range;
    let (top, bottom, right) = bar.margins;
    let mut cb = ChartBuilder::on(area)
        .margin_top(top)
        .margin_bottom(bottom)
        .margin_right(right)
        .y_label_area_size(0)
        .right_y_label_area_size(bar.label_area)
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(draw_err)?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(bar.label)
        .label_style((FONT, bar.fonts.0))
        .axis_desc_style((FONT, bar.fonts.1))
        .y_label_formatter(&|v| tick(*v))
        .draw()
        .map_err(draw_err)?;
    let n = 200;
    cb.draw_series((0..n).map(|i| {
        let y0 = lo + (hi - lo) * i as f64 / n as f64;
        let y1 = lo + (hi - lo) * (i + 1) as f64 / n as f64;
        Rectangle::new([(0.0, y0), (1.0, y1)], colour(0.5 * (y0 + y1)).filled())
    }))
    .map_err(draw_err)?;
    Ok(())
}
