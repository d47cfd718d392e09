//! An operator's handle on a running loop (`LoopControl`): pause holds the inputs exactly,
//! resume moves on, a stop to the best input leaves the plant there, going to the best input
//! keeps to the rate limit on every sample.

mod common;

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use common::{ch28, endpoint, python_plant, summary_json, Seen};
use smesc_loop::{
    Connection, Loop, LoopControl, LoopOptions, Mode, OnStop, PlantFault, PlantInfo, Reading,
};
use smesc_sim::{MapSpec, Scenario};

type Script = Box<dyn FnMut(u64, &LoopControl) + Send>;

/// The ch. 2.8 map in this process, which records every input it is sent and runs `script`
/// with the sample's index (counted from 0) before it answers: the script's command takes
/// effect at the step of that very sample.
struct Scripted {
    map: MapSpec,
    seen: Arc<Mutex<Seen>>,
    modes: Arc<Mutex<Vec<Mode>>>,
    control: Arc<LoopControl>,
    script: Script,
    /// A sample index whose measurement is made far better than the map's (the best input).
    spike: Option<u64>,
    count: u64,
}

impl Connection for Scripted {
    fn sample(&mut self, inputs: &[f64], _deadline: Instant) -> Result<Reading, PlantFault> {
        let k = self.count;
        self.count += 1;
        self.seen.lock().unwrap().inputs.push(inputs.to_vec());
        self.modes.lock().unwrap().push(self.control.mode());
        (self.script)(k, &self.control);
        let y = if self.spike == Some(k) {
            10.0
        } else {
            self.map.eval(inputs)
        };
        Ok(Reading {
            y,
            degraded: false,
            clamped: false,
            round_trip: Duration::ZERO,
        })
    }

    fn stop(&mut self, inputs: &[f64], reason: &str) -> Result<(), PlantFault> {
        self.seen.lock().unwrap().stop = Some((inputs.to_vec(), reason.to_string()));
        Ok(())
    }
}

struct Ran {
    seen: Seen,
    modes: Vec<Mode>,
    summary: serde_json::Value,
    control: Arc<LoopControl>,
}

fn run_scripted(s: &Scenario, spike: Option<u64>, script: Script) -> Ran {
    let dir = tempfile::tempdir().unwrap();
    let control = Arc::new(LoopControl::new());
    let seen = Arc::new(Mutex::new(Seen::default()));
    let modes = Arc::new(Mutex::new(Vec::new()));
    let plant = Scripted {
        map: s.plant.map.clone(),
        seen: Arc::clone(&seen),
        modes: Arc::clone(&modes),
        control: Arc::clone(&control),
        script,
        spike,
        count: 0,
    };
    let options = LoopOptions {
        out: Some(dir.path().to_path_buf()),
        control: Some(Arc::clone(&control)),
        ..LoopOptions::default()
    };
    let info = PlantInfo::new("scripted", vec!["x1".into(), "x2".into()], vec![-1.5, -1.5]);
    Loop::new(s.clone(), options)
        .unwrap()
        .run(plant, info)
        .unwrap();
    let seen = seen.lock().unwrap().clone();
    let modes = modes.lock().unwrap().clone();
    Ran {
        seen,
        modes,
        summary: summary_json(dir.path()),
        control,
    }
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn pause_holds_the_inputs_exactly_and_resume_moves_on() {
    let s = ch28(&["loop.samples=800"]);
    let ran = run_scripted(
        &s,
        None,
        Box::new(|k, c| match k {
            200 => c.pause(),
            400 => c.resume(),
            _ => {}
        }),
    );
    let inputs = &ran.seen.inputs;
    // 800 samples and the final measurement.
    assert_eq!(inputs.len(), 801);
    // The pause asked for at sample 200 holds the step of that sample: the plant is sent the
    // same input, bit for bit, from sample 200 to the resume's sample 400.
    let held = &inputs[200];
    for (k, x) in inputs.iter().enumerate().take(401).skip(200) {
        let same = x.iter().zip(held).all(|(a, b)| a.to_bits() == b.to_bits());
        assert!(same, "sample {k}: {x:?} differs from the held {held:?}");
    }
    // Before the pause and after the resume the controller moves the input every sample.
    assert_ne!(inputs[199], inputs[200]);
    assert_ne!(inputs[400], inputs[401]);
    let moved = inputs[401..800].windows(2).filter(|w| w[0] != w[1]).count();
    assert!(
        moved > 390,
        "only {moved} of 399 samples after the resume moved"
    );
    let d = &ran.summary["loop"];
    assert_eq!(d["paused_samples"], 200);
    assert_eq!(ran.summary["stop_reason"], "samples");
    assert_eq!(ran.control.status().paused_samples, 200);
    assert!(ran.control.status().stopped);
}

#[test]
fn paused_controller_resumes_where_it_was_not_where_the_clock_is() {
    // The pause does not step the controller: after a pause of 200 samples the inputs follow
    // the same path the unpaused run took, 200 samples later.
    let s = ch28(&["loop.samples=700"]);
    let plain = run_scripted(&s, None, Box::new(|_, _| {}));
    let paused = run_scripted(
        &s,
        None,
        Box::new(|k, c| match k {
            100 => c.pause(),
            300 => c.resume(),
            _ => {}
        }),
    );
    for k in 0..=100 {
        assert_eq!(plain.seen.inputs[k], paused.seen.inputs[k], "sample {k}");
    }
    for k in 101..500 {
        assert_eq!(
            plain.seen.inputs[k],
            paused.seen.inputs[k + 200],
            "sample {k} of the plain run against {} of the paused one",
            k + 200
        );
    }
}

#[test]
fn stop_to_best_leaves_the_plant_at_the_best_input() {
    let s = ch28(&["loop.samples=5000"]);
    // Without a spike the climb's last input is its best: the measurement of sample 1000 is
    // made the best by far, so that the stop has somewhere else to go.
    let ran = run_scripted(
        &s,
        Some(1000),
        Box::new(|k, c| {
            if k == 3000 {
                c.stop(OnStop::Best);
            }
        }),
    );
    let inputs = &ran.seen.inputs;
    // The sample of the stop is the last: no final measurement after an operator's stop.
    assert_eq!(inputs.len(), 3001);
    let best = &inputs[1000];
    assert_ne!(inputs.last().unwrap(), best);
    let (stop_at, reason) = ran.seen.stop.clone().unwrap();
    assert_eq!(
        &stop_at, best,
        "the plant was left at {stop_at:?}, the best is {best:?}"
    );
    assert!(
        reason.starts_with("cancelled: the operator stopped the run"),
        "{reason}"
    );
    assert_eq!(ran.summary["stop_reason"], "cancelled");
    let d = &ran.summary["loop"];
    assert_eq!(d["on_stop"], "best");
    assert_eq!(d["best_y"], 10.0);
    assert_eq!(floats(&d["stop_inputs"]), *best);
    assert_eq!(floats(&d["best_x"]), *best);
    let st = ran.control.status();
    assert_eq!(st.stop_reason.as_deref(), Some("cancelled"));
    assert_eq!(st.stop_inputs.as_deref(), Some(&best[..]));
    assert_eq!(st.stop_status.as_deref(), Some("acknowledged"));
}

#[test]
fn go_to_best_keeps_to_the_rate_limit_on_every_sample_then_holds() {
    let rate = 2.0;
    let s = ch28(&["loop.samples=3000", "controller.max_rate=2.0"]);
    let max_step = rate * s.dt_s;
    // The measurement of sample 50 is the best by far: its input is where the way leads.
    let ran = run_scripted(
        &s,
        Some(50),
        Box::new(|k, c| match k {
            1200 => c.go_to_best(),
            2800 => c.stop(OnStop::Last),
            _ => {}
        }),
    );
    let inputs = &ran.seen.inputs;
    let best = inputs[50].clone();
    assert_eq!(floats(&ran.summary["loop"]["best_x"]), best);
    let far = inputs[1200]
        .iter()
        .zip(&best)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let needed = (far / max_step).ceil() as usize;
    assert!(
        needed > 100,
        "the way back should take many samples, {needed}"
    );
    for (k, w) in inputs.windows(2).enumerate() {
        for i in 0..2 {
            let d = (w[1][i] - w[0][i]).abs();
            assert!(
                d <= max_step * (1.0 + 1e-9),
                "sample {}: input {} moved by {d} > max_rate dt = {max_step}",
                k + 1,
                i + 1
            );
        }
    }
    // It arrives exactly at the best input within the samples the distance needs, then holds
    // there, paused, until the stop.
    let arrived = (1200..inputs.len())
        .find(|&k| inputs[k] == best)
        .expect("never reached the best input");
    assert!(
        arrived <= 1201 + needed,
        "arrived at {arrived}, needed {needed}"
    );
    assert!(inputs[arrived..].iter().all(|x| *x == best));
    assert_eq!(ran.modes[1300.min(arrived - 1)], Mode::GoingToBest);
    assert_eq!(ran.modes[arrived + 1], Mode::Paused);
    assert_eq!(ran.seen.stop.as_ref().unwrap().0, best);
    assert_eq!(ran.summary["stop_reason"], "cancelled");
    assert_eq!(ran.summary["loop"]["paused_samples"], 2800 - 1200 + 1);
}

/// Waits until `f` holds, for at most 30 s.
fn wait_for(what: &str, mut f: impl FnMut() -> bool) {
    let start = Instant::now();
    while !f() {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "timed out: {what}"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn the_example_plant_is_held_by_a_pause_and_left_at_the_best_input() {
    let s = ch28(&["loop.t_end=100"]);
    let dir = tempfile::tempdir().unwrap();
    let control = Arc::new(LoopControl::new());
    let options = LoopOptions {
        out: Some(dir.path().to_path_buf()),
        control: Some(Arc::clone(&control)),
        ..LoopOptions::default()
    };
    let lp = Loop::new(s, options).unwrap();
    let runner = std::thread::spawn(move || lp.run_link(endpoint(&python_plant())).unwrap());
    let c = Arc::clone(&control);
    wait_for("300 samples", || c.status().samples >= 300);
    control.pause();
    let paused_at = control.status().samples;
    wait_for("300 paused samples", || c.status().paused_samples >= 300);
    control.resume();
    wait_for("200 samples more", || c.status().samples >= paused_at + 600);
    let st = control.status();
    assert_eq!(st.mode, Some(Mode::Running));
    assert_eq!(st.pacing, "lockstep");
    assert!(st.best_y.is_some());
    control.stop(OnStop::Best);
    let report = runner.join().unwrap();

    let samples = control.drain_samples();
    let held: Vec<_> = samples.iter().filter(|s| s.mode == Mode::Paused).collect();
    assert!(held.len() >= 300, "{} paused samples", held.len());
    assert!(
        held.iter().all(|s| s.x == held[0].x),
        "the inputs moved while paused"
    );
    let first = samples.iter().position(|s| s.mode == Mode::Paused).unwrap();
    let last = samples
        .iter()
        .rposition(|s| s.mode == Mode::Paused)
        .unwrap();
    assert_eq!(last - first + 1, held.len(), "one pause, without gaps");
    assert_ne!(samples[last + 2].x, held[0].x, "the resume did not move on");
    // The trace is what the plant was sent: the same inputs, held.
    let trace = common::read(dir.path(), "trace.csv");
    let x1 = common::col(&trace, "x1");
    let x2 = common::col(&trace, "x2");
    let (k0, k1) = (held[0].k as usize, held.last().unwrap().k as usize);
    assert!((k0..=k1).all(|k| x1[k] == x1[k0] && x2[k] == x2[k0]));

    let d = &report.summary.details;
    assert_eq!(report.summary.run.stop_reason.name(), "cancelled");
    assert_eq!(d.on_stop, "best");
    assert_eq!(Some(d.stop_inputs.clone()), d.best_x);
    assert_eq!(d.stop_status, "acknowledged");
    assert_eq!(d.paused_samples, held.len() as u64);
    let st = control.status();
    assert!(st.stopped);
    assert_eq!(st.stop_inputs, d.best_x);
}
