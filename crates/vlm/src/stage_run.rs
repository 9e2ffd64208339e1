//! Bookkeeping of one running stage: queries made, time spent, warnings.

use std::sync::Mutex;
use std::sync::atomic::{AtomicU32, Ordering};

use tokio::time::Instant;

use crate::report::{StageReport, StageSource};
use crate::stage::Stage;

/// One stage in progress. Shared by the concurrent queries of the stage; the lock
/// guards only a push to the warnings and is never held across an await.
#[derive(Debug)]
pub(crate) struct StageRun {
    pub(crate) stage: Stage,
    /// When its work began and ended: stages that run side by side report their own
    /// time, not the time until both are done.
    span: Mutex<(Instant, Option<Instant>)>,
    queries: AtomicU32,
    warnings: Mutex<Vec<String>>,
}

impl StageRun {
    pub(crate) fn start(stage: Stage) -> Self {
        Self {
            stage,
            span: Mutex::new((Instant::now(), None)),
            queries: AtomicU32::new(0),
            warnings: Mutex::new(Vec::new()),
        }
    }

    pub(crate) fn count_query(&self) {
        self.queries.fetch_add(1, Ordering::Relaxed);
    }

    pub(crate) fn warn(&self, warning: String) {
        tracing::info!(stage = %self.stage, %warning, "setup warning");
        if let Ok(mut warnings) = self.warnings.lock() {
            warnings.push(warning);
        }
    }

    /// The stage's report; its warnings go to `warnings`.
    /// The stage's work begins now (it waited for another stage's result).
    pub(crate) fn begin(&self) {
        if let Ok(mut span) = self.span.lock() {
            *span = (Instant::now(), None);
        }
    }

    /// The stage's work is done; later bookkeeping does not count towards its time.
    pub(crate) fn end(&self) {
        if let Ok(mut span) = self.span.lock() {
            span.1.get_or_insert_with(Instant::now);
        }
    }

    pub(crate) fn finish(self, source: StageSource, warnings: &mut Vec<String>) -> StageReport {
        if let Ok(mut own) = self.warnings.into_inner() {
            warnings.append(&mut own);
        }
        let seconds = match self.span.into_inner() {
            Ok((begun, ended)) => ended
                .unwrap_or_else(Instant::now)
                .saturating_duration_since(begun)
                .as_secs_f64(),
            Err(_) => 0.0,
        };
        StageReport {
            stage: self.stage,
            queries: self.queries.into_inner(),
            seconds,
            source,
        }
    }
}
