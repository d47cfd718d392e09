//! Numbers in text: the renderings the tables, reports and figure captions share
//! ([`fmt_num`] and [`fmt_vec`] are `smesc_sim`'s, which every printed summary uses).

pub use smesc_sim::numfmt::{fmt_num, fmt_vec};

/// A number rounded to 2 significant digits, for prose ("at about 5.4 s", "about 13000 s").
#[must_use]
pub fn fmt_about(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let magnitude = x.abs().log10().floor() as i32;
    let scale = 10f64.powi(magnitude - 1);
    let rounded = (x / scale).round() * scale;
    // Rounding may carry into the next decade (9.96 -> 10).
    let magnitude = rounded.abs().log10().floor() as i32;
    let decimals = (1 - magnitude).max(0) as usize;
    format!("{rounded:.decimals$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn about_keeps_two_significant_digits() {
        assert_eq!(fmt_about(5.404), "5.4");
        assert_eq!(fmt_about(12987.3), "13000");
        assert_eq!(fmt_about(242.9), "240");
        assert_eq!(fmt_about(0.0915), "0.092");
        assert_eq!(fmt_about(-67.8), "-68");
        assert_eq!(fmt_about(-1.2203), "-1.2");
        assert_eq!(fmt_about(9.96), "10");
        assert_eq!(fmt_about(0.0), "0");
    }
}
