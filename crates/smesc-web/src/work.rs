//! CPU-bound work of a request (parsing and checking a scenario, building its plant, the
//! level-set grid, writing a trace) runs on blocking threads, never on the async runtime's: at
//! most [`Work::workers`] pieces at once, each request within a time budget. Past the budget the
//! request is answered, and the work is told it was abandoned (loops that check the flag stop;
//! a parse that cannot be interrupted finishes in the background, still holding its worker, so
//! that the CPU it takes stays bounded).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use tokio::sync::Semaphore;
use tokio::time::Instant;

use crate::error::ApiError;

/// Cloned, it is the same pool: the clones share its permits.
#[derive(Clone)]
pub(crate) struct Work {
    permits: Arc<Semaphore>,
    workers: usize,
    budget: Duration,
}

impl Work {
    /// A pool of as many workers as the machine has cores (2 to 8), each request given
    /// `budget`.
    pub(crate) fn new(budget: Duration) -> Self {
        let workers = std::thread::available_parallelism()
            .map_or(2, std::num::NonZeroUsize::get)
            .clamp(2, 8);
        Self {
            permits: Arc::new(Semaphore::new(workers)),
            workers,
            budget,
        }
    }

    /// How many pieces of work may run at once.
    pub(crate) fn workers(&self) -> usize {
        self.workers
    }

    /// Runs `f` on a blocking thread once a worker is free. `what` names the work in messages
    /// ("checking the scenario"). `f` gets a flag that is set when the request gave up on it.
    pub(crate) async fn run<T, F>(&self, what: &'static str, f: F) -> Result<T, ApiError>
    where
        T: Send + 'static,
        F: FnOnce(&AtomicBool) -> Result<T, ApiError> + Send + 'static,
    {
        let deadline = Instant::now() + self.budget;
        let budget = self.budget.as_secs_f64();
        let permit = match tokio::time::timeout_at(
            deadline,
            Arc::clone(&self.permits).acquire_owned(),
        )
        .await
        {
            Ok(Ok(permit)) => permit,
            Ok(Err(_)) => return Err(ApiError::internal(format!("{what}: no workers left"))),
            Err(_) => {
                return Err(ApiError::busy(format!(
                    "the server is busy: its {} workers were all taken for the {budget} s this \
                     request may wait; try again in a moment",
                    self.workers
                )))
            }
        };
        let abandoned = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&abandoned);
        let task = tokio::task::spawn_blocking(move || {
            let _permit = permit;
            f(&flag)
        });
        match tokio::time::timeout_at(deadline, task).await {
            Ok(Ok(result)) => result,
            Ok(Err(e)) => Err(ApiError::internal(format!("{what} failed: {e}"))),
            Err(_) => {
                abandoned.store(true, Ordering::Relaxed);
                Err(ApiError::unprocessable(
                    format!(
                        "{what} took longer than this server's budget of {budget} s per \
                         request; make it smaller or simpler (or raise the budget with \
                         `smesc serve --work-timeout`)"
                    ),
                    None,
                ))
            }
        }
    }
}
