//! What several of the simulator's test files build.

/// The bowl `y = -sum (x_i - c_i)^2` with `c_i = 0.2 sin(i)`, from the origin, for `method`
/// over `t_end` seconds at dt = 1e-4, with `extra` lines after `method` in `[controller]` (or
/// tables after it).
pub fn bowl(method: &str, n: usize, t_end: f64, extra: &str) -> String {
    let c: Vec<f64> = (1..=n).map(|i| 0.2 * (i as f64).sin()).collect();
    let terms: Vec<String> = c
        .iter()
        .enumerate()
        .map(|(i, ci)| format!("(x{} - ({ci}))^2", i + 1))
        .collect();
    let list = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    format!(
        "name = \"bowl-{n}\"\nt_end = {t_end}\ndt = 1e-4\n\n[plant]\nkind = \"static\"\n\
         objective = \"-({})\"\nx0 = [{}]\noptimum = [{}]\n\n[controller]\n\
         method = \"{method}\"\n{extra}",
        terms.join(" + "),
        list(&vec![0.0; n]),
        list(&c),
    )
}
