//! Several methods on one scenario's plant from the same initial condition, tabulated.

use serde::Serialize;
use smesc_sim::{run_method, Method, RunOptions, RunOutput, Scenario, Summary};

use crate::LabError;

/// One row of the comparison table.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// The method.
    pub method: Method,
    /// First time after which ||x - x*|| < tolerance to the end (s); null if never.
    pub reach_time: Option<f64>,
    /// First time ||x - x*|| < tolerance (s); null if never.
    pub first_reach_time: Option<f64>,
    /// Final distance from the optimum.
    pub error_final: Option<f64>,
    /// Final `|y - y*|`.
    pub y_error_final: Option<f64>,
    /// Final noise-free objective.
    pub y_final: f64,
    /// Peak-to-peak of y over the tail.
    pub residual_y: f64,
    /// Largest peak-to-peak of the inputs over the tail.
    pub residual_x: f64,
    /// Integral of sum_i |u_i| over the run.
    pub control_effort: f64,
    /// Simulated steps per wall-clock second.
    pub steps_per_second: f64,
    /// Warnings of the run (band skips, non-finite measurements).
    pub warnings: Vec<String>,
}

impl Row {
    /// The row of a run.
    #[must_use]
    pub fn from_summary(s: &Summary) -> Self {
        let mut warnings = Vec::new();
        if let Some(d) = &s.discretization {
            warnings.push(d.message.clone());
        }
        if s.non_finite_measurements > 0 {
            warnings.push(format!(
                "{} non-finite measurements",
                s.non_finite_measurements
            ));
        }
        Self {
            method: s.method,
            reach_time: s.reach_time,
            first_reach_time: s.first_reach_time,
            error_final: s.error_final,
            y_error_final: s.y_error_final,
            y_final: s.y_final,
            residual_y: s.residual.y_ptp,
            residual_x: s.residual.x_ptp.iter().copied().fold(0.0, f64::max),
            control_effort: s.control_effort,
            steps_per_second: s.steps_per_second,
            warnings,
        }
    }
}

/// Runs each of `methods` on `scenario`, in order, handing every finished run to `done` (which
/// writes it, so nothing computed is lost if a later method fails) and returning the table.
/// Every controller is built before any runs, so a bad key fails fast.
pub fn compare<E: From<LabError>>(
    scenario: &Scenario,
    methods: &[Method],
    mut done: impl FnMut(Method, &RunOutput, &[Row]) -> Result<(), E>,
) -> Result<Vec<Row>, E> {
    for &m in methods {
        scenario
            .build_controller(m)
            .map_err(|e| E::from(LabError::from(e)))?;
    }
    let mut rows = Vec::new();
    for &m in methods {
        let out = run_method(scenario, m, RunOptions::default())
            .map_err(|e| E::from(LabError::from(e)))?;
        rows.push(Row::from_summary(&out.summary));
        done(m, &out, &rows)?;
    }
    Ok(rows)
}

/// Writes the table as CSV (a method name that needs it quoted as RFC 4180 says).
pub fn write_csv(rows: &[Row], w: &mut impl std::io::Write) -> std::io::Result<()> {
    let mut csv = csv::Writer::from_writer(w);
    csv.write_record([
        "method",
        "reach_time",
        "first_reach_time",
        "error_final",
        "y_error_final",
        "y_final",
        "residual_y",
        "residual_x",
        "control_effort",
        "steps_per_second",
    ])?;
    let f = |v: Option<f64>| v.map_or_else(String::new, |x| x.to_string());
    for r in rows {
        csv.write_record([
            r.method.name().to_string(),
            f(r.reach_time),
            f(r.first_reach_time),
            f(r.error_final),
            f(r.y_error_final),
            r.y_final.to_string(),
            r.residual_y.to_string(),
            r.residual_x.to_string(),
            r.control_effort.to_string(),
            r.steps_per_second.to_string(),
        ])?;
    }
    csv.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_read_as_csv_with_the_numbers_as_rust_prints_them() {
        let row = |method: Method| Row {
            method,
            reach_time: Some(1.5),
            first_reach_time: None,
            error_final: Some(1e-17),
            y_error_final: Some(0.0),
            y_final: f64::NAN,
            residual_y: 0.1 + 0.2,
            residual_x: f64::INFINITY,
            control_effort: 2.0,
            steps_per_second: 1e7,
            warnings: Vec::new(),
        };
        let mut out = Vec::new();
        write_csv(
            &[row(Method::Monitoring), row(Method::PeriodicSwitching)],
            &mut out,
        )
        .unwrap();
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        // The numbers as Rust prints them, as the table always had them.
        assert_eq!(
            lines[1],
            "monitoring,1.5,,0.00000000000000001,0,NaN,0.30000000000000004,inf,2,10000000"
        );
        let cells = crate::shard::tests::rfc4180(&text);
        assert_eq!(cells[0].len(), 10);
        assert_eq!(cells[2][0], "periodic-switching");
        assert_eq!(cells[2][1..], cells[1][1..]);
    }
}
