//! Arbitrary text as a scenario file: reading it (TOML, the typed tables, every range check)
//! never panics, an error names the file and stays short, and a scenario that is accepted
//! builds the controller of every method and its plant without panicking. Nothing runs.
#![no_main]

use libfuzzer_sys::fuzz_target;
use smesc_plants::Plant;
use smesc_scenario::plants::StaticMap;
use smesc_scenario::{Method, Scenario};

/// Longest message an error may have: the file name, the key (quoted at most twice) and the
/// clipped lines of the message, each with the note of how long it was.
const MAX_MESSAGE: usize = 64
    + 2 * (smesc_scenario::error::MAX_KEY_QUOTE + 32)
    + smesc_scenario::error::MAX_MESSAGE_LINES * (smesc_scenario::error::MAX_MESSAGE_LINE + 32);

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let scenario = match Scenario::from_toml(text, "fuzz.toml") {
        Ok(s) => s,
        Err(e) => {
            let message = e.to_string();
            assert!(message.starts_with("fuzz.toml"), "{message}");
            assert!(
                message.len() <= MAX_MESSAGE,
                "a {}-byte message for a {}-byte input",
                message.len(),
                data.len()
            );
            return;
        }
    };
    assert!(scenario.t_end_s.is_finite() && scenario.t_end_s > 0.0);
    assert!(scenario.dt_s > 0.0 && scenario.dt_s <= scenario.t_end_s);
    assert!(scenario.record_every >= 1);
    let n = scenario.inputs();
    assert!(n >= 1);
    // The selected method was checked on reading: it must build.
    let controller = scenario.build_controller(scenario.method);
    assert!(controller.is_ok(), "{:?}", controller.err());
    for m in Method::ALL {
        let _ = scenario.build_controller(m);
        let _ = scenario.input_limits(m);
    }
    let plant = &scenario.plant;
    match &plant.model {
        Some(model) => {
            if let Ok(mut p) = model.build(&plant.x0) {
                // One evaluation at the start, as the first step of a run would.
                let _ = p.output(&plant.x0, 0.0);
            }
        }
        None => {
            let map = &plant.map;
            let mut p = StaticMap::new(|x: &[f64], t| map.eval_at(x, t), n, plant.optimum.as_deref());
            let _ = p.output(&plant.x0, 0.0);
        }
    }
});
