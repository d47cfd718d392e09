//! A run's summary in words, as `smesc run` prints it.

use std::fmt;

use smesc_sim::Summary;

use crate::numfmt::{fmt_num, fmt_vec};

/// The summary in words: `format!("{}", SummaryText(&summary))`.
pub struct SummaryText<'a>(pub &'a Summary);

impl fmt::Display for SummaryText<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = self.0;
        writeln!(
            f,
            "{}: {} with n = {}, {} steps ({} s at dt = {} s)",
            s.name, s.method, s.n, s.steps, s.t_end, s.dt
        )?;
        writeln!(f, "  {}", s.x_final_text())?;
        match (s.y_optimum, s.y_error_final) {
            (Some(ys), Some(ey)) => writeln!(
                f,
                "  y_final = {}   y* = {}   |y - y*| = {}",
                fmt_num(s.y_final),
                fmt_num(ys),
                fmt_num(ey)
            )?,
            _ => writeln!(f, "  y_final = {}", fmt_num(s.y_final))?,
        }
        if s.optimum.is_some() {
            match s.reach_time {
                Some(t) => writeln!(
                    f,
                    "  reach time (||x - x*|| < {} from then to the end): {} s (first below it \
                     at {} s)",
                    s.tolerance,
                    fmt_num(t),
                    s.first_reach_time.map_or("-".into(), fmt_num)
                )?,
                None => writeln!(
                    f,
                    "  reach time: not reached (||x - x*|| does not end below {})",
                    s.tolerance
                )?,
            }
        }
        // A residual over no finite sample is undefined, not `-inf`.
        let y_ptp = if s.residual.y_ptp.is_nan() {
            "undefined (no finite measurement)".to_string()
        } else {
            fmt_num(s.residual.y_ptp)
        };
        writeln!(
            f,
            "  residual from t = {} s: y peak-to-peak {y_ptp}, x peak-to-peak {}",
            fmt_num(s.residual.from_t),
            fmt_vec(&s.residual.x_ptp)
        )?;
        writeln!(f, "  sign switchings: {}", s.switches)?;
        if s.non_finite_measurements > 0 {
            writeln!(
                f,
                "  non-finite measurements: {} (input held at each)",
                s.non_finite_measurements
            )?;
        }
        writeln!(f, "  {:.3e} steps/s", s.steps_per_second)
    }
}
