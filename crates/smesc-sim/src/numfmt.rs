//! Numbers in text: the rendering every printed summary, table and caption shares.

/// A number with 4 significant digits, in plain or scientific notation as fits.
#[must_use]
pub fn fmt_num(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let a = x.abs();
    if (1e-3..1e5).contains(&a) {
        let digits = (3 - a.log10().floor() as i32).max(0) as usize;
        format!("{x:.digits$}")
    } else {
        format!("{x:.3e}")
    }
}

/// A compact rendering of a vector of numbers, `[a, b, ...]`, each as [`fmt_num`].
#[must_use]
pub fn fmt_vec(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| fmt_num(*x)).collect();
    format!("[{}]", parts.join(", "))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn four_significant_digits_plain_or_scientific() {
        assert_eq!(fmt_num(4.94217), "4.942");
        assert_eq!(fmt_num(-28.2064), "-28.21");
        assert_eq!(fmt_num(0.0328812), "0.03288");
        assert_eq!(fmt_num(29001.2), "29001");
        assert_eq!(fmt_num(1.984e-4), "1.984e-4");
        assert_eq!(fmt_num(2.5e5), "2.500e5");
        assert_eq!(fmt_num(0.0), "0");
        assert_eq!(fmt_num(f64::NAN), "NaN");
        assert_eq!(fmt_vec(&[0.1625, -1.5]), "[0.1625, -1.500]");
    }
}
