//! The archive of runs: folders made by `new_run` and written whole, folders of `smesc run
//! --out` and `smesc loop` read as they are, and damaged or half-written folders listed as such
//! with the reason, never failing the listing.

use std::fs;
use std::path::Path;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use smesc_sim::archive::{
    Kind, Status, MAX_LIST_ENTRIES, RUNNING_FILE, SCENARIO_FILE, SUMMARY_FILE, TRACE_FILE,
};
use smesc_sim::{Archive, RunOptions, Scenario};

const SHORT: &str = r#"
name = "bowl"
t_end = 0.5
dt = 1e-3
[plant]
kind = "static"
objective = "-(x1^2 + x2^2)"
x0 = [0.5, -0.5]
optimum = [0.0, 0.0]
[controller]
method = "monitoring"
"#;

fn at(secs: u64) -> SystemTime {
    UNIX_EPOCH + Duration::from_secs(secs)
}

/// A run of the short scenario written into a fresh run folder, as the server does it.
fn archived_run(archive: &Archive, when: SystemTime) -> (String, smesc_sim::RunOutput) {
    let scenario = Scenario::from_toml(SHORT, "bowl.toml").unwrap();
    let out = smesc_sim::run(&scenario, RunOptions::default()).unwrap();
    let dir = archive
        .new_run(when, &scenario.name, scenario.method.name())
        .unwrap();
    dir.write_scenario(scenario.source_text()).unwrap();
    dir.write_summary(&out.summary).unwrap();
    dir.write_trace(&out.trace).unwrap();
    let id = dir.id().to_string();
    dir.finish();
    (id, out)
}

#[test]
fn a_complete_run_is_listed_with_its_summary() {
    let root = tempfile::tempdir().unwrap();
    let archive = Archive::open(root.path()).unwrap();
    let (id, out) = archived_run(&archive, at(1_798_072_457));
    assert!(id.starts_with("20261224T003417Z-bowl-monitoring-"), "{id}");
    assert_eq!(id.len(), "20261224T003417Z-bowl-monitoring-".len() + 6);
    let list = archive.list().unwrap();
    assert_eq!(list.len(), 1);
    let e = &list[0];
    assert_eq!(e.id, id);
    assert_eq!(e.status, Status::Complete, "{:?}", e.reason);
    assert_eq!(e.reason, None);
    assert_eq!(e.kind, Kind::Sim);
    assert_eq!(e.when.as_deref(), Some("2026-12-24T00:34:17Z"));
    assert_eq!(e.scenario.as_deref(), Some("bowl"));
    assert_eq!(e.method.as_deref(), Some("monitoring"));
    assert_eq!(e.plant.as_deref(), Some("static"));
    assert_eq!(e.stop_reason.as_deref(), Some("end"));
    assert_eq!(e.steps, Some(500));
    assert_eq!(e.samples, None);
    assert_eq!(e.y_final, Some(out.summary.y_final));
    assert_eq!(e.best_y, Some(out.summary.y_final));
    assert_eq!(e.trace.as_deref(), Some(TRACE_FILE));
    assert!(e.has_scenario);
    assert_eq!(e.checkpoint, None);
    // What was written reads back: the scenario as run, the trace row for row.
    assert_eq!(
        fs::read_to_string(e.scenario_path().unwrap()).unwrap(),
        SHORT
    );
    let csv = fs::read_to_string(e.trace_path().unwrap()).unwrap();
    assert_eq!(csv.lines().count() - 1, out.summary.trace_rows);
    // No file is left behind but the run's own.
    let mut files: Vec<String> = fs::read_dir(&e.path)
        .unwrap()
        .map(|f| f.unwrap().file_name().into_string().unwrap())
        .collect();
    files.sort();
    assert_eq!(files, [SCENARIO_FILE, SUMMARY_FILE, TRACE_FILE]);
    assert_eq!(archive.get(&id).unwrap(), *e);
}

#[test]
fn a_run_being_written_is_running_until_finished() {
    let root = tempfile::tempdir().unwrap();
    let archive = Archive::open(root.path()).unwrap();
    let dir = archive
        .new_run(at(1_798_072_457), "bowl", "gradient")
        .unwrap();
    assert!(dir.path().join(RUNNING_FILE).is_file());
    let e = archive.get(dir.id()).unwrap();
    assert_eq!(e.status, Status::Running);
    assert_eq!(e.scenario.as_deref(), Some("bowl"));
    assert_eq!(e.method.as_deref(), Some("gradient"));
    assert_eq!(e.stop_reason, None);
    // Its summary written, its trace not yet: still running, not damaged.
    let scenario = Scenario::from_toml(SHORT, "bowl.toml").unwrap();
    let out = smesc_sim::run(&scenario, RunOptions::default()).unwrap();
    dir.write_summary(&out.summary).unwrap();
    assert_eq!(archive.get(dir.id()).unwrap().status, Status::Running);
    dir.write_trace(&out.trace).unwrap();
    let id = dir.id().to_string();
    dir.finish();
    let e = archive.get(&id).unwrap();
    assert_eq!(e.status, Status::Complete, "{:?}", e.reason);
    assert!(!e.path.join(RUNNING_FILE).exists());

    // A folder whose writer went away before its summary is damaged, not running.
    let dropped = archive
        .new_run(at(1_798_072_458), "bowl", "newton")
        .unwrap();
    let id = dropped.id().to_string();
    drop(dropped);
    let e = archive.get(&id).unwrap();
    assert_eq!(e.status, Status::Damaged);
    assert_eq!(e.reason.as_deref(), Some("no summary.json"));
    // A marker left by a process that is gone says so.
    if Path::new("/proc/self").exists() {
        let ghost = root.path().join("20261224T003419Z-bowl-newton-000001");
        fs::create_dir(&ghost).unwrap();
        fs::write(ghost.join(RUNNING_FILE), "4000000000\n").unwrap();
        let e = archive.get("20261224T003419Z-bowl-newton-000001").unwrap();
        assert_eq!(e.status, Status::Damaged);
        assert_eq!(
            e.reason.as_deref(),
            Some("not finished: its writer (process 4000000000) is gone")
        );
    }
}

#[test]
fn damaged_folders_are_listed_with_the_reason_and_unknown_files_ignored() {
    let root = tempfile::tempdir().unwrap();
    let archive = Archive::open(root.path()).unwrap();
    let (good, _) = archived_run(&archive, at(1_798_072_400));
    let good_dir = root.path().join(&good);
    let copy = |name: &str| {
        let d = root.path().join(name);
        fs::create_dir(&d).unwrap();
        for f in [SUMMARY_FILE, TRACE_FILE] {
            fs::copy(good_dir.join(f), d.join(f)).unwrap();
        }
        d
    };
    // A summary that is not JSON.
    let d = copy("20261224T010000Z-bowl-monitoring-000001");
    fs::write(d.join(SUMMARY_FILE), "not json").unwrap();
    // A summary cut short.
    let d = copy("20261224T010001Z-bowl-monitoring-000002");
    let text = fs::read_to_string(d.join(SUMMARY_FILE)).unwrap();
    fs::write(d.join(SUMMARY_FILE), &text[..text.len() / 2]).unwrap();
    // A trace cut short, in the middle of a row.
    let d = copy("20261224T010002Z-bowl-monitoring-000003");
    let csv = fs::read(d.join(TRACE_FILE)).unwrap();
    fs::write(d.join(TRACE_FILE), &csv[..csv.len() - 3]).unwrap();
    // No trace at all.
    let d = copy("20261224T010003Z-bowl-monitoring-000004");
    fs::remove_file(d.join(TRACE_FILE)).unwrap();
    // JSON, but not a run's summary.
    let d = copy("20261224T010004Z-bowl-monitoring-000005");
    fs::write(d.join(SUMMARY_FILE), "{\"hello\": 1}").unwrap();
    // A summary over the cap is not read.
    let d = copy("20261224T010005Z-bowl-monitoring-000006");
    fs::write(d.join(SUMMARY_FILE), vec![b' '; (1 << 20) + 1]).unwrap();
    // Unknown files, hidden folders and files at the root are not runs.
    fs::write(root.path().join("notes.txt"), "x").unwrap();
    fs::create_dir(root.path().join(".new-half-made")).unwrap();
    fs::write(good_dir.join("plot.png"), "x").unwrap();

    let list = archive.list().unwrap();
    let got: Vec<(&str, Status, Option<&str>)> = list
        .iter()
        .map(|e| (&e.id[..], e.status, e.reason.as_deref()))
        .collect();
    let json = "summary.json: not valid JSON (cut short?): ";
    assert_eq!(got.len(), 7, "{got:#?}");
    // Newest first.
    assert_eq!(got[6], (&good[..], Status::Complete, None));
    assert_eq!(
        got[0].2,
        Some("summary.json: larger than 1048576 bytes, not read")
    );
    assert_eq!(
        got[1].2,
        Some("summary.json: no `name`: not a run's summary")
    );
    assert_eq!(got[2].2, Some("no trace.csv or trace.parquet"));
    assert_eq!(
        got[3].2,
        Some("trace.csv: cut short (its last line is not whole)")
    );
    assert!(got[4].2.unwrap().starts_with(json), "{:?}", got[4]);
    assert!(got[5].2.unwrap().starts_with(json), "{:?}", got[5]);
    assert!(got[..6].iter().all(|g| g.1 == Status::Damaged));
    // A damaged folder still says what its name does.
    assert_eq!(list[4].scenario.as_deref(), Some("bowl"));
    assert_eq!(list[4].method.as_deref(), Some("monitoring"));
    assert_eq!(list[4].when.as_deref(), Some("2026-12-24T01:00:01Z"));
    // And a trace cut short keeps the summary's numbers.
    assert_eq!(list[3].steps, Some(500));
}

#[test]
fn a_loop_folder_is_a_loop_with_its_checkpoint() {
    let root = tempfile::tempdir().unwrap();
    let d = root.path().join("20261224T020000Z-plant-monitoring-abcdef");
    fs::create_dir(&d).unwrap();
    // The fields of `smesc loop`'s summary the listing reads.
    fs::write(
        d.join(SUMMARY_FILE),
        r#"{"name": "beamline", "method": "monitoring", "steps": 1200, "t_end": 12.0,
            "y_final": null, "stop_reason": "interrupted", "plant": "link",
            "loop": {"samples": 1201, "best_y": 3.5, "plant_name": "ch2.8 map",
                     "endpoint": "python3 plant.py"}}"#,
    )
    .unwrap();
    fs::write(d.join(TRACE_FILE), "t,y\n0,1\n").unwrap();
    fs::write(d.join("faults.csv"), "step,kind\n").unwrap();
    fs::write(d.join("checkpoint.json"), "{}").unwrap();
    let archive = Archive::open(root.path()).unwrap();
    let e = archive
        .get("20261224T020000Z-plant-monitoring-abcdef")
        .unwrap();
    assert_eq!(e.status, Status::Complete, "{:?}", e.reason);
    assert_eq!(e.kind, Kind::Loop);
    assert_eq!(e.scenario.as_deref(), Some("beamline"));
    assert_eq!(e.plant.as_deref(), Some("ch2.8 map"));
    assert_eq!(e.stop_reason.as_deref(), Some("interrupted"));
    assert_eq!(e.best_y, Some(3.5));
    assert_eq!(e.y_final, None);
    assert_eq!(e.samples, Some(1201));
    assert_eq!(e.steps, Some(1200));
    assert_eq!(
        e.checkpoint.as_deref(),
        Some(d.join("checkpoint.json").as_path())
    );
    // A loop stopped without its summary (killed): damaged, its checkpoint still named.
    fs::remove_file(d.join(SUMMARY_FILE)).unwrap();
    let e = archive
        .get("20261224T020000Z-plant-monitoring-abcdef")
        .unwrap();
    assert_eq!(e.status, Status::Damaged);
    assert_eq!(e.kind, Kind::Loop);
    assert!(e.checkpoint.is_some());
}

#[test]
fn listings_are_capped_and_ids_are_plain_names() {
    let root = tempfile::tempdir().unwrap();
    for i in 0..(MAX_LIST_ENTRIES + 5) {
        fs::create_dir(
            root.path()
                .join(format!("20260101T{i:06}Z-s-monitoring-{i:06x}")),
        )
        .unwrap();
    }
    let archive = Archive::open(root.path()).unwrap();
    let list = archive.list().unwrap();
    assert_eq!(list.len(), MAX_LIST_ENTRIES);
    // The newest kept.
    assert_eq!(list[0].id, "20260101T001004Z-s-monitoring-0003ec");
    let some = archive.list_at_most(3).unwrap();
    assert_eq!(some.entries.len(), 3);
    assert_eq!(some.left_off, MAX_LIST_ENTRIES + 2);
    for bad in ["", "..", ".", "../x", "a/b", ".running", "nothing-here"] {
        let e = archive.get(bad).unwrap_err();
        assert!(e.is_input());
        assert_eq!(e.to_string(), format!("no run {bad:?} in the archive"));
    }
    let file = root.path().join("file");
    fs::write(&file, "x").unwrap();
    assert_eq!(
        Archive::open(&file).unwrap_err().to_string(),
        format!("{}: not a folder of runs", file.display())
    );
    assert!(Archive::create(&file).is_err());
    let made = Archive::create(root.path().join("a/b")).unwrap();
    assert!(made.root().is_dir());
    assert!(made.list().unwrap().is_empty());
}
