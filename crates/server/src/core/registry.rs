//! The open episodes, keyed by unguessable 128-bit ids.
//!
//! A sharded map keeps calls on different episodes from contending; each episode has
//! its own mutex, held only for synchronous per-frame work (never across an await).
//! Capacity is reserved before the (slow) setup runs, so concurrent opens cannot
//! overshoot the limit, and an abandoned setup gives its place back on drop. Whether an
//! episode is alive (open, closed, expired, someone else's) is decided here alone, and
//! the registry keeps the active-episodes gauge itself.

use std::fmt;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

use dashmap::DashMap;

use crate::core::error::{EndReason, ServiceError, echo};
use crate::metrics;
use tokio_util::sync::CancellationToken;

/// An episode's id: 128 random bits, shown as 32 lowercase hex digits.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct EpisodeId(u128);

impl EpisodeId {
    /// A fresh id from the thread-local CSPRNG (ChaCha, seeded by the OS).
    pub fn random() -> Self {
        Self(rand::random())
    }

    /// Parses the 32-hex-digit form; anything else is INVALID_ARGUMENT.
    pub fn parse(text: &str) -> Result<Self, ServiceError> {
        let valid = text.len() == 32 && text.bytes().all(|b| b.is_ascii_hexdigit());
        match u128::from_str_radix(text, 16) {
            Ok(value) if valid => Ok(Self(value)),
            _ => Err(ServiceError::invalid(
                "episode_id",
                format!(
                    "expected the 32 hex digits that OpenEpisode returned, got {}",
                    echo(text)
                ),
            )),
        }
    }
}

impl fmt::Display for EpisodeId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:032x}", self.0)
    }
}

impl fmt::Debug for EpisodeId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "EpisodeId({self})")
    }
}

/// One open episode and its bookkeeping.
#[derive(Debug)]
pub struct EpisodeEntry<T> {
    id: EpisodeId,
    /// Who opened it (a hash of the bearer token, 0 without auth); other callers get
    /// NOT_FOUND, exactly as for an unknown id.
    owner: u64,
    opened: Instant,
    /// Milliseconds after `opened` of the last call; read by the sweep.
    last_used_ms: AtomicU64,
    /// Cancelled when the registry lets the episode go (closed or expired), so that a
    /// stream holding the entry ends with it instead of outliving it.
    ended: CancellationToken,
    state: Mutex<T>,
}

impl<T> EpisodeEntry<T> {
    /// The episode's id.
    pub fn id(&self) -> EpisodeId {
        self.id
    }

    /// Seconds since the episode was opened.
    pub fn age(&self) -> Duration {
        self.opened.elapsed()
    }

    /// Time since the last call on the episode.
    pub fn idle(&self) -> Duration {
        let last = Duration::from_millis(self.last_used_ms.load(Ordering::Relaxed));
        self.opened.elapsed().saturating_sub(last)
    }

    /// Marks the episode as used now (so the sweep leaves it alone).
    pub fn touch(&self) {
        let now = u64::try_from(self.opened.elapsed().as_millis()).unwrap_or(u64::MAX);
        self.last_used_ms.store(now, Ordering::Relaxed);
    }

    /// Whether the registry has let the episode go.
    pub fn is_ended(&self) -> bool {
        self.ended.is_cancelled()
    }

    /// Resolves once the registry has let the episode go.
    pub async fn ended(&self) {
        self.ended.cancelled().await;
    }

    /// Locks the episode's state. A panic while locked cannot leave it half-updated in
    /// a way later frames would trust less than a fresh lock, so poison is ignored.
    pub fn lock(&self) -> MutexGuard<'_, T> {
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

/// A place held for an episode whose setup is running. Dropping it unused frees it.
#[derive(Debug)]
pub struct Reservation {
    open: Arc<AtomicUsize>,
    used: bool,
}

impl Drop for Reservation {
    fn drop(&mut self) {
        if !self.used {
            self.open.fetch_sub(1, Ordering::AcqRel);
        }
    }
}

/// The open episodes of one server.
#[derive(Debug)]
pub struct EpisodeRegistry<T> {
    episodes: DashMap<EpisodeId, Arc<EpisodeEntry<T>>>,
    /// Recently closed or expired ids with their owner, so the owner's late calls learn
    /// why (anyone else gets the NOT_FOUND of an id never seen).
    ended: DashMap<EpisodeId, Ended>,
    /// Open episodes plus reservations.
    open: Arc<AtomicUsize>,
    max_open: usize,
    remember_ended: Duration,
}

/// Why and when an episode ended, and whose it was.
#[derive(Debug, Clone, Copy)]
struct Ended {
    reason: EndReason,
    at: Instant,
    owner: u64,
}

/// The most ended ids remembered at once; beyond it, late calls get a plain NOT_FOUND.
const MAX_REMEMBERED_ENDED: usize = 100_000;

impl<T> EpisodeRegistry<T> {
    /// An empty registry holding at most `max_open` episodes.
    pub fn new(max_open: usize, remember_ended: Duration) -> Self {
        metrics::episodes_limit(max_open);
        Self {
            episodes: DashMap::new(),
            ended: DashMap::new(),
            open: Arc::new(AtomicUsize::new(0)),
            max_open,
            remember_ended,
        }
    }

    /// The configured limit.
    pub fn max_open(&self) -> usize {
        self.max_open
    }

    /// Episodes open now (reservations not counted).
    pub fn len(&self) -> usize {
        self.episodes.len()
    }

    /// Whether no episode is open.
    pub fn is_empty(&self) -> bool {
        self.episodes.is_empty()
    }

    /// Holds a place for a new episode, or RESOURCE_EXHAUSTED when the limit is reached.
    pub fn reserve(&self) -> Result<Reservation, ServiceError> {
        self.open
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |open| {
                (open < self.max_open).then_some(open + 1)
            })
            .map_err(|_| ServiceError::TooManyEpisodes { max: self.max_open })?;
        Ok(Reservation {
            open: Arc::clone(&self.open),
            used: false,
        })
    }

    /// Opens an episode in a reserved place and returns its entry.
    pub fn insert(
        &self,
        mut reservation: Reservation,
        owner: u64,
        state: T,
    ) -> Arc<EpisodeEntry<T>> {
        reservation.used = true;
        let entry = Arc::new(EpisodeEntry {
            id: EpisodeId::random(),
            owner,
            opened: Instant::now(),
            last_used_ms: AtomicU64::new(0),
            ended: CancellationToken::new(),
            state: Mutex::new(state),
        });
        self.episodes.insert(entry.id, Arc::clone(&entry));
        self.report_active();
        entry
    }

    /// The episode with this id, if `owner` opened it; touches it.
    pub fn get(&self, id: EpisodeId, owner: u64) -> Result<Arc<EpisodeEntry<T>>, ServiceError> {
        let entry = self.peek(id, owner)?;
        entry.touch();
        Ok(entry)
    }

    /// Like [`get`](Self::get) without touching: a look that does not keep the episode
    /// alive.
    pub fn peek(&self, id: EpisodeId, owner: u64) -> Result<Arc<EpisodeEntry<T>>, ServiceError> {
        match self.episodes.get(&id) {
            Some(entry) if entry.owner == owner => Ok(Arc::clone(entry.value())),
            Some(_) => Err(ServiceError::EpisodeNotFound { id: id.to_string() }),
            None => Err(self.not_found(id, owner)),
        }
    }

    /// Removes the episode (if `owner` opened it) and remembers why.
    pub fn remove(
        &self,
        id: EpisodeId,
        owner: u64,
        reason: EndReason,
    ) -> Result<Arc<EpisodeEntry<T>>, ServiceError> {
        match self
            .episodes
            .remove_if(&id, |_, entry| entry.owner == owner)
        {
            Some((_, entry)) => {
                self.open.fetch_sub(1, Ordering::AcqRel);
                entry.ended.cancel();
                self.remember(id, owner, reason);
                self.report_active();
                Ok(entry)
            }
            None if self.episodes.contains_key(&id) => {
                Err(ServiceError::EpisodeNotFound { id: id.to_string() })
            }
            None => Err(self.not_found(id, owner)),
        }
    }

    /// Removes every episode idle for longer than `idle_timeout` and forgets ended ids
    /// older than the memory window. Returns the expired entries.
    pub fn sweep(&self, idle_timeout: Duration) -> Vec<Arc<EpisodeEntry<T>>> {
        let idle: Vec<EpisodeId> = self
            .episodes
            .iter()
            .filter(|entry| entry.idle() > idle_timeout)
            .map(|entry| *entry.key())
            .collect();
        let mut expired = Vec::with_capacity(idle.len());
        for id in idle {
            // Re-check under the shard lock: a call may have touched it meanwhile.
            if let Some((_, entry)) = self.episodes.remove_if(&id, |_, e| e.idle() > idle_timeout) {
                self.open.fetch_sub(1, Ordering::AcqRel);
                entry.ended.cancel();
                self.remember(id, entry.owner, EndReason::Expired);
                expired.push(entry);
            }
        }
        let window = self.remember_ended;
        self.ended.retain(|_, ended| ended.at.elapsed() <= window);
        if !expired.is_empty() {
            self.report_active();
        }
        expired
    }

    /// Removes and returns every episode (used at shutdown).
    pub fn drain(&self) -> Vec<Arc<EpisodeEntry<T>>> {
        let ids: Vec<EpisodeId> = self.episodes.iter().map(|e| *e.key()).collect();
        let drained = ids
            .into_iter()
            .filter_map(|id| self.episodes.remove(&id))
            .map(|(_, entry)| {
                self.open.fetch_sub(1, Ordering::AcqRel);
                // Work still running on it stops at its next frame.
                entry.ended.cancel();
                entry
            })
            .collect();
        self.report_active();
        drained
    }

    fn report_active(&self) {
        metrics::episodes_active(self.episodes.len());
    }

    fn remember(&self, id: EpisodeId, owner: u64, reason: EndReason) {
        if self.ended.len() < MAX_REMEMBERED_ENDED {
            let at = Instant::now();
            self.ended.insert(id, Ended { reason, at, owner });
        }
    }

    /// The NOT_FOUND that calls on `entry` get now that it has ended.
    pub fn gone(&self, entry: &EpisodeEntry<T>, owner: u64) -> ServiceError {
        self.not_found(entry.id, owner)
    }

    /// NOT_FOUND for `id`: why it ended, if `owner` opened it and it ended recently;
    /// else exactly what an id never seen gets.
    fn not_found(&self, id: EpisodeId, owner: u64) -> ServiceError {
        match self.ended.get(&id) {
            Some(ended) if ended.owner == owner => ServiceError::EpisodeEnded {
                id: id.to_string(),
                reason: ended.reason,
                ago_seconds: ended.at.elapsed().as_secs_f64(),
            },
            _ => ServiceError::EpisodeNotFound { id: id.to_string() },
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;

    fn registry(max: usize) -> EpisodeRegistry<u32> {
        EpisodeRegistry::new(max, Duration::from_secs(60))
    }

    #[test]
    fn ids_round_trip_and_reject_other_text() {
        let id = EpisodeId::random();
        assert_eq!(EpisodeId::parse(&id.to_string()).unwrap(), id);
        assert_eq!(id.to_string().len(), 32);
        for bad in [
            "",
            "xyz",
            "+0000000000000000000000000000001",
            &"f".repeat(33),
        ] {
            let err = EpisodeId::parse(bad).unwrap_err();
            assert!(
                err.to_string()
                    .starts_with("episode_id: expected the 32 hex digits"),
                "{err}"
            );
        }
    }

    #[test]
    fn the_limit_counts_reservations_and_frees_them_on_drop() {
        let registry = registry(2);
        let first = registry.reserve().unwrap();
        let second = registry.reserve().unwrap();
        let err = registry.reserve().unwrap_err();
        assert!(matches!(err, ServiceError::TooManyEpisodes { max: 2 }));
        drop(second);
        let entry = registry.insert(registry.reserve().unwrap(), 0, 1);
        assert!(
            registry.reserve().is_err(),
            "one open and one reserved fill the limit"
        );
        drop(first);
        registry.remove(entry.id(), 0, EndReason::Closed).unwrap();
        assert!(registry.reserve().is_ok());
    }

    #[test]
    fn closed_and_foreign_episodes_are_not_found() {
        let registry = registry(4);
        let entry = registry.insert(registry.reserve().unwrap(), 7, 1);
        let id = entry.id();
        assert!(matches!(
            registry.get(id, 8),
            Err(ServiceError::EpisodeNotFound { .. })
        ));
        assert!(matches!(
            registry.remove(id, 8, EndReason::Closed),
            Err(ServiceError::EpisodeNotFound { .. })
        ));
        assert_eq!(*registry.get(id, 7).unwrap().lock(), 1);
        registry.remove(id, 7, EndReason::Closed).unwrap();
        let err = registry.get(id, 7).unwrap_err();
        assert!(err.to_string().contains("it was closed"), "{err}");
        let unknown = registry.get(EpisodeId::random(), 7).unwrap_err();
        assert!(matches!(unknown, ServiceError::EpisodeNotFound { .. }));
        // Another token learns nothing of the closed episode: its answer is the one
        // for an id never seen, message included.
        let foreign = registry.get(id, 8).unwrap_err();
        assert!(matches!(foreign, ServiceError::EpisodeNotFound { .. }));
        assert_eq!(
            foreign.to_string(),
            ServiceError::EpisodeNotFound { id: id.to_string() }.to_string()
        );
    }

    #[test]
    fn the_sweep_expires_idle_episodes_only() {
        let registry = registry(4);
        let idle = registry.insert(registry.reserve().unwrap(), 0, 1);
        std::thread::sleep(Duration::from_millis(300));
        let busy = registry.insert(registry.reserve().unwrap(), 0, 2);
        let expired = registry.sweep(Duration::from_millis(200));
        assert_eq!(expired.len(), 1);
        assert_eq!(expired[0].id(), idle.id());
        assert!(registry.get(busy.id(), 0).is_ok());
        let err = registry.get(idle.id(), 0).unwrap_err();
        assert!(err.to_string().contains("expired"), "{err}");
        assert_eq!(registry.len(), 1);
    }
}
