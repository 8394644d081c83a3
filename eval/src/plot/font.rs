//! Registers the bundled DejaVu Sans (Bitstream Vera licence, companion/assets/) as plotters'
//! "sans-serif" font, once per process.

use std::sync::OnceLock;

/// DejaVu Sans 2.37 from Debian's fonts-dejavu-core (licence: assets/DejaVuSans-LICENSE.txt).
static DEJAVU_SANS: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// Font family name used by every chart.
pub const FONT_FAMILY: &str = "sans-serif";

/// Makes sure the font is registered; returns false if the bundled file could not be parsed.
pub fn ensure_font() -> bool {
    static OK: OnceLock<bool> = OnceLock::new();
    *OK.get_or_init(|| {
        let mut ok = true;
        for style in [plotters::style::FontStyle::Normal, plotters::style::FontStyle::Bold] {
            ok &= plotters::style::register_font(FONT_FAMILY, style, DEJAVU_SANS).is_ok();
        }
        ok
    })
}
