//! Where frame work runs. Most frames take microseconds and are applied on the async
//! thread that received them. Work whose worst case is costlier (a plan near
//! `limits.max_frame_cost`, or a long PushFrames batch) runs on the blocking pool
//! instead, a bounded number at a time, so that it can neither stall the runtime's
//! reactor (health, other episodes, the drain) nor take every core.

use std::sync::Arc;

use tokio::sync::Semaphore;

use crate::core::error::ServiceError;

/// Work at most this costly (in the rectangle operations of `FrameCost`, about 0.2 ms)
/// runs inline; above it, the hand-over to a blocking thread is worth its tens of
/// microseconds.
pub const INLINE_COST: u64 = 200_000;

/// Runs frame work inline or on a bounded share of the blocking pool.
#[derive(Debug, Clone)]
pub struct FramePool {
    permits: Arc<Semaphore>,
    threads: usize,
}

impl FramePool {
    /// A pool running at most `threads` costly pieces of work at once.
    pub fn new(threads: usize) -> Self {
        let threads = threads.max(1);
        Self {
            permits: Arc::new(Semaphore::new(threads)),
            threads,
        }
    }

    /// One thread fewer than the machine has cores (at least one), which leaves a core
    /// to the async threads however much costly work queues up.
    pub fn for_this_machine() -> Self {
        let cores = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
        Self::new(cores.saturating_sub(1))
    }

    /// Threads costly work may use at once.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Runs `work`, whose worst case is `cost`: inline when cheap, else on a blocking
    /// thread once the pool has room. Dropping the returned future does not stop work
    /// already handed over; `work` checks its own cancellation between frames.
    pub async fn run<T, F>(&self, cost: u64, work: F) -> Result<T, ServiceError>
    where
        T: Send + 'static,
        F: FnOnce() -> T + Send + 'static,
    {
        if cost <= INLINE_COST {
            return Ok(work());
        }
        let permit = Arc::clone(&self.permits)
            .acquire_owned()
            .await
            .map_err(|_| ServiceError::Internal("the frame pool is closed".into()))?;
        tokio::task::spawn_blocking(move || {
            let _permit = permit;
            work()
        })
        .await
        .map_err(|error| ServiceError::Internal(format!("frame work failed: {error}")))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::time::Duration;

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn cheap_work_runs_inline_and_costly_work_elsewhere() {
        let pool = FramePool::new(1);
        let here = std::thread::current().id();
        let inline = pool.run(INLINE_COST, std::thread::current).await.unwrap();
        assert_eq!(inline.id(), here);
        let away = pool
            .run(INLINE_COST + 1, std::thread::current)
            .await
            .unwrap();
        assert_ne!(away.id(), here);
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn costly_work_runs_at_most_threads_at_once() {
        let pool = FramePool::new(2);
        let running = Arc::new(AtomicUsize::new(0));
        let most = Arc::new(AtomicUsize::new(0));
        let jobs = (0..6).map(|_| {
            let (pool, running, most) = (pool.clone(), Arc::clone(&running), Arc::clone(&most));
            tokio::spawn(async move {
                pool.run(u64::MAX, move || {
                    let now = running.fetch_add(1, Ordering::SeqCst) + 1;
                    most.fetch_max(now, Ordering::SeqCst);
                    std::thread::sleep(Duration::from_millis(30));
                    running.fetch_sub(1, Ordering::SeqCst);
                })
                .await
                .unwrap();
            })
        });
        for job in jobs.collect::<Vec<_>>() {
            job.await.unwrap();
        }
        let most = most.load(Ordering::SeqCst);
        assert!((1..=2).contains(&most), "{most} at once");
    }
}
