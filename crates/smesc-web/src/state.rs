//! What the handlers share: the options, the run slots, the worker pool and the store of
//! finished traces.

use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use smesc_sim::{Method, Trace};
use tokio::sync::Semaphore;

use crate::options::ServeOptions;
use crate::work::Work;

/// Finished traces kept for download, oldest dropped first, up to this many values in all.
const TRACE_STORE_VALUES: usize = 40_000_000;
/// A run whose traces would hold more values than this is not recorded (no CSV download).
pub(crate) const TRACE_RUN_VALUES: usize = 20_000_000;

pub(crate) struct AppState {
    pub(crate) opts: ServeOptions,
    /// One permit per run simulated at the same time.
    pub(crate) runs: Arc<Semaphore>,
    /// The blocking threads that check scenarios, evaluate grids and write traces.
    pub(crate) work: Work,
    next_id: AtomicU64,
    traces: Mutex<TraceStore>,
    /// The runs in progress, by id: their cancel flags, which a stop request raises.
    in_progress: Mutex<HashMap<u64, Arc<AtomicBool>>>,
    /// The live plants and their runs.
    pub(crate) console: Arc<crate::plants::Console>,
}

#[derive(Default)]
struct TraceStore {
    values: usize,
    runs: VecDeque<StoredRun>,
}

struct StoredRun {
    id: u64,
    scenario: String,
    traces: Vec<(Method, Arc<Trace>)>,
    values: usize,
}

/// The values a trace holds, as the store counts them.
pub(crate) fn trace_values(trace: &Trace) -> usize {
    trace.len() * (5 + 2 * trace.x.len() + usize::from(trace.y_true.is_some()))
}

impl AppState {
    pub(crate) fn new(opts: ServeOptions) -> Self {
        let work = Work::new(opts.work_timeout);
        Self {
            console: Arc::new(crate::plants::Console::new(
                opts.plants.clone(),
                opts.plants_out.clone(),
                opts.archive_dir.clone(),
                work.clone(),
            )),
            runs: Arc::new(Semaphore::new(opts.max_concurrent_runs)),
            work,
            opts,
            next_id: AtomicU64::new(1),
            traces: Mutex::default(),
            in_progress: Mutex::default(),
        }
    }

    pub(crate) fn runs_in_progress(&self) -> usize {
        self.opts.max_concurrent_runs - self.runs.available_permits()
    }

    pub(crate) fn next_run_id(&self) -> u64 {
        self.next_id.fetch_add(1, Ordering::Relaxed)
    }

    /// Marks run `id` as in progress, stopped by raising `cancel`.
    pub(crate) fn track_run(&self, id: u64, cancel: Arc<AtomicBool>) {
        self.in_progress
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .insert(id, cancel);
    }

    /// Run `id` is over.
    pub(crate) fn untrack_run(&self, id: u64) {
        self.in_progress
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .remove(&id);
    }

    /// Raises the cancel flag of run `id`; `false` when no such run is in progress.
    pub(crate) fn stop_run(&self, id: u64) -> bool {
        let runs = self.in_progress.lock().unwrap_or_else(|p| p.into_inner());
        runs.get(&id)
            .map(|cancel| cancel.store(true, Ordering::Relaxed))
            .is_some()
    }

    pub(crate) fn store_traces(&self, id: u64, scenario: String, traces: Vec<(Method, Trace)>) {
        let traces: Vec<(Method, Arc<Trace>)> =
            traces.into_iter().map(|(m, t)| (m, Arc::new(t))).collect();
        let values = traces.iter().map(|(_, t)| trace_values(t)).sum();
        let mut store = self.traces.lock().unwrap_or_else(|p| p.into_inner());
        while !store.runs.is_empty() && store.values + values > TRACE_STORE_VALUES {
            if let Some(old) = store.runs.pop_front() {
                store.values -= old.values;
            }
        }
        store.values += values;
        store.runs.push_back(StoredRun {
            id,
            scenario,
            traces,
            values,
        });
    }

    pub(crate) fn trace(&self, id: u64, method: Method) -> Option<(String, Arc<Trace>)> {
        let store = self.traces.lock().unwrap_or_else(|p| p.into_inner());
        let run = store.runs.iter().find(|r| r.id == id)?;
        let (_, t) = run.traces.iter().find(|(m, _)| *m == method)?;
        Some((run.scenario.clone(), Arc::clone(t)))
    }
}
