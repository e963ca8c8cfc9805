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
