//! The running fake server: `POST /v1/chat/completions` (OpenAI) and `POST /v1/messages`
//! (Anthropic) on 127.0.0.1, with the calls it saw and its peak concurrency.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use axum::routing::post;

use crate::script::Script;
use crate::stage::FakeStage;

/// The model name the fake expects in every request.
pub const MODEL: &str = "fake-qwen2-vl";
/// The API key the Anthropic endpoint expects in `x-api-key`.
pub const ANTHROPIC_KEY: &str = "test-anthropic-key";

/// One request the server saw (faulty answers included).
#[derive(Debug, Clone)]
pub struct Call {
    pub stage: FakeStage,
    pub api: &'static str,
    pub system: String,
    pub user: String,
    pub has_image: bool,
    /// The answer-length field the request used and its value.
    pub token_limit: (&'static str, u64),
    pub temperature: f64,
}

/// State shared by the handlers and the handle.
#[derive(Debug, Default)]
pub(crate) struct Shared {
    pub(crate) script: Mutex<Script>,
    pub(crate) calls: Mutex<Vec<Call>>,
    pub(crate) violations: Mutex<Vec<String>>,
    pub(crate) broken_sent: Mutex<Vec<String>>,
    in_flight: AtomicUsize,
    peak: AtomicUsize,
}

/// Locks `mutex`; a test that panicked while holding it has already failed.
pub(crate) fn lock<T>(mutex: &Mutex<T>) -> MutexGuard<'_, T> {
    mutex.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Counts a request in flight until dropped, keeping the peak.
pub(crate) struct InFlight<'a>(&'a Shared);

impl<'a> InFlight<'a> {
    pub(crate) fn enter(shared: &'a Shared) -> Self {
        let now = shared.in_flight.fetch_add(1, Ordering::SeqCst) + 1;
        shared.peak.fetch_max(now, Ordering::SeqCst);
        Self(shared)
    }
}

impl Drop for InFlight<'_> {
    fn drop(&mut self) {
        self.0.in_flight.fetch_sub(1, Ordering::SeqCst);
    }
}

/// The running fake server; dropping it stops it.
#[derive(Debug)]
pub struct FakeVlm {
    addr: SocketAddr,
    shared: Arc<Shared>,
    shutdown: Option<tokio::sync::oneshot::Sender<()>>,
}

impl FakeVlm {
    /// Starts the server on 127.0.0.1:0 with the PlaceSameColor answers.
    ///
    /// # Panics
    /// When no loopback port can be bound: a test has nothing better to do then.
    #[allow(clippy::expect_used)]
    pub async fn start() -> Self {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
            .await
            .expect("bind the fake VLM on 127.0.0.1:0");
        Self::serve(listener)
    }

    /// Serves on `listener` (to bring a stopped fake back on the same port).
    ///
    /// # Panics
    /// When the listener has no local address.
    #[allow(clippy::expect_used)]
    pub fn serve(listener: tokio::net::TcpListener) -> Self {
        let addr = listener
            .local_addr()
            .expect("the fake VLM's listener has an address");
        let shared = Arc::new(Shared::default());
        let app = axum::Router::new()
            .route("/v1/chat/completions", post(crate::api::openai))
            .route("/v1/messages", post(crate::api::anthropic))
            .with_state(Arc::clone(&shared));
        let (tx, rx) = tokio::sync::oneshot::channel::<()>();
        tokio::spawn(async move {
            let served = axum::serve(listener, app)
                .with_graceful_shutdown(async {
                    let _ = rx.await;
                })
                .await;
            if let Err(error) = served {
                eprintln!("fake VLM stopped: {error}");
            }
        });
        Self {
            addr,
            shared,
            shutdown: Some(tx),
        }
    }

    /// The listening address.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The OpenAI-style base URL (`.../v1`).
    pub fn openai_url(&self) -> String {
        format!("http://{}/v1", self.addr)
    }

    /// The Anthropic-style base URL (the root).
    pub fn anthropic_url(&self) -> String {
        format!("http://{}", self.addr)
    }

    /// Changes the script.
    pub fn script(&self, change: impl FnOnce(&mut Script)) {
        change(&mut lock(&self.shared.script));
    }

    /// Every request seen so far.
    pub fn calls(&self) -> Vec<Call> {
        lock(&self.shared.calls).clone()
    }

    /// The number of requests seen so far.
    pub fn requests(&self) -> usize {
        lock(&self.shared.calls).len()
    }

    /// The requests of one stage seen so far.
    pub fn count(&self, stage: FakeStage) -> usize {
        lock(&self.shared.calls)
            .iter()
            .filter(|call| call.stage == stage)
            .count()
    }

    /// The most requests that were being answered at once.
    pub fn peak_concurrency(&self) -> usize {
        self.shared.peak.load(Ordering::SeqCst)
    }

    /// Request-shape problems seen (none expected).
    pub fn violations(&self) -> Vec<String> {
        lock(&self.shared.violations).clone()
    }
}

impl Drop for FakeVlm {
    fn drop(&mut self) {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
    }
}
