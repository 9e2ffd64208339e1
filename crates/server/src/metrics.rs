//! Prometheus metrics: every series this server records, each behind a typed function,
//! the process-wide recorder, and the `/metrics` HTTP endpoint that serves them on a
//! listener bound by the caller.
//!
//! Names carry their unit (`_seconds`, `_total`); label values come from small fixed
//! sets (method, code, reason, stage, backend, outcome, kind) so series stay bounded.

use std::sync::OnceLock;
use std::time::Duration;

use axum::Router;
use axum::http::header;
use axum::response::IntoResponse;
use axum::routing::get;
use hyper_util::rt::{TokioExecutor, TokioIo, TokioTimer};
use hyper_util::server::conn::auto;
use hyper_util::server::graceful::GracefulShutdown;
use hyper_util::service::TowerToHyperService;
use tokio::net::TcpListener;

use crate::connection_deadlines::{Deadlined, Deadlines};
use metrics_exporter_prometheus::{Matcher, PrometheusBuilder, PrometheusHandle};
use tokio_util::sync::CancellationToken;

pub const RPC_DURATION: &str = "t2reward_rpc_duration_seconds";
pub const EPISODES_ACTIVE: &str = "t2reward_episodes_active";
pub const EPISODES_OPENED: &str = "t2reward_episodes_opened_total";
pub const EPISODES_CLOSED: &str = "t2reward_episodes_closed_total";
pub const FRAMES: &str = "t2reward_frames_total";
pub const DECISIONS: &str = "t2reward_decisions_total";
pub const FRAME_DURATION: &str = "t2reward_frame_duration_seconds";
pub const FRAME_LATENCY: &str = "t2reward_frame_seconds";
pub const AFFORDANCE_ERRORS: &str = "t2reward_affordance_errors_total";
pub const AUTH_FAILURES: &str = "t2reward_auth_failures_total";
pub const EPISODES_LIMIT: &str = "t2reward_episodes_limit";
pub const DEGENERATE_WEIGHTS: &str = "t2reward_degenerate_weights_total";

/// Histogram buckets for RPC and setup latencies: 50 µs to 2 min, since a frame costs
/// microseconds and a VLM setup costs seconds.
const LATENCY_BUCKETS: &[f64] = &[
    0.00005, 0.0001, 0.00025, 0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0,
    2.5, 5.0, 10.0, 30.0, 60.0, 120.0,
];

/// Buckets for a frame's time in the server, received to answered: 10 µs to 1 s, finest
/// around the 1-5 ms where a tail target lies.
const FRAME_LATENCY_BUCKETS: &[f64] = &[
    0.00001, 0.000025, 0.00005, 0.0001, 0.00025, 0.0005, 0.00075, 0.001, 0.0015, 0.002, 0.003,
    0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 1.0,
];

/// Buckets for the in-process cost of one frame: 1 µs to 10 ms.
const FRAME_BUCKETS: &[f64] = &[
    0.000001, 0.0000025, 0.000005, 0.00001, 0.000025, 0.00005, 0.0001, 0.00025, 0.0005, 0.001,
    0.0025, 0.01,
];

static HANDLE: OnceLock<PrometheusHandle> = OnceLock::new();

/// The process-wide Prometheus recorder, installed on first use. `metrics` has one
/// global recorder per process, so every server in the process shares it.
pub fn handle() -> &'static PrometheusHandle {
    HANDLE.get_or_init(|| {
        let builder = PrometheusBuilder::new()
            .set_buckets_for_metric(Matcher::Full(FRAME_DURATION.into()), FRAME_BUCKETS)
            .and_then(|b| {
                b.set_buckets_for_metric(Matcher::Full(FRAME_LATENCY.into()), FRAME_LATENCY_BUCKETS)
            })
            .and_then(|b| {
                b.set_buckets_for_metric(Matcher::Suffix("_seconds".into()), LATENCY_BUCKETS)
            });
        let recorder = match builder {
            Ok(builder) => builder.build_recorder(),
            // The bucket lists are constants and non-empty; fall back to summaries.
            Err(_) => PrometheusBuilder::new().build_recorder(),
        };
        let handle = recorder.handle();
        // Another recorder may already be installed (an embedding program's); then our
        // handle still renders, just without that program's series.
        let _ = metrics::set_global_recorder(recorder);
        describe();
        handle
    })
}

/// Registers the HELP text and unit of every series, the VLM crate's included.
fn describe() {
    metrics::describe_histogram!(
        RPC_DURATION,
        metrics::Unit::Seconds,
        "Duration of gRPC calls by method and status code."
    );
    metrics::describe_gauge!(EPISODES_ACTIVE, "Episodes open now.");
    metrics::describe_gauge!(
        EPISODES_LIMIT,
        "Episodes that may be open at once (setups in progress included)."
    );
    metrics::describe_counter!(EPISODES_OPENED, "Episodes opened.");
    metrics::describe_counter!(
        EPISODES_CLOSED,
        "Episodes ended, by reason (closed, expired, shutdown)."
    );
    metrics::describe_counter!(FRAMES, "Frames applied to episodes.");
    metrics::describe_counter!(DECISIONS, "Decision frames answered with a reward.");
    metrics::describe_histogram!(
        FRAME_DURATION,
        metrics::Unit::Seconds,
        "In-process cost of applying one frame."
    );
    metrics::describe_histogram!(
        FRAME_LATENCY,
        metrics::Unit::Seconds,
        "Time from a frame's message arriving to its reply being handed to the transport, \
         by path (stream: StreamFrames, batch: StepBatch, push: PushFrames); queueing in the \
         server included."
    );
    metrics::describe_counter!(
        AFFORDANCE_ERRORS,
        "Affordance evaluations that were undefined on a frame, by kind."
    );
    metrics::describe_counter!(
        DEGENERATE_WEIGHTS,
        "Filter steps whose particle weights all vanished (reset to uniform)."
    );
    metrics::describe_counter!(
        AUTH_FAILURES,
        "Calls refused by bearer-token authentication, by reason (missing, invalid)."
    );
    t2reward_vlm::metrics::describe();
}

/// Records one finished call of `method` with its gRPC code.
pub fn rpc_duration(method: &'static str, code: tonic::Code, took: Duration) {
    metrics::histogram!(RPC_DURATION, "method" => method, "code" => code_label(code))
        .record(took.as_secs_f64());
}

/// The number of episodes open now.
pub fn episodes_active(open: usize) {
    metrics::gauge!(EPISODES_ACTIVE).set(open as f64);
}

/// The configured limit on open episodes.
pub fn episodes_limit(max_open: usize) {
    metrics::gauge!(EPISODES_LIMIT).set(max_open as f64);
}

pub fn episode_opened() {
    metrics::counter!(EPISODES_OPENED).increment(1);
}

/// `count` episodes ended for `reason` (`closed`, `expired`, `shutdown`).
pub fn episodes_closed(reason: &'static str, count: usize) {
    metrics::counter!(EPISODES_CLOSED, "reason" => reason).increment(count as u64);
}

/// The handles of the per-frame series, looked up once: a lookup hashes the series'
/// key, and these are recorded hundreds of thousands of times a second.
struct FrameSeries {
    frames: metrics::Counter,
    decisions: metrics::Counter,
    duration: metrics::Histogram,
    /// By [`FramePath`], in its order.
    latency: [metrics::Histogram; 3],
}

fn frame_series() -> &'static FrameSeries {
    static SERIES: OnceLock<FrameSeries> = OnceLock::new();
    SERIES.get_or_init(|| {
        // Handles made before the recorder is installed would record nowhere.
        let _ = handle();
        let latency = |path: FramePath| metrics::histogram!(FRAME_LATENCY, "path" => path.as_str());
        FrameSeries {
            frames: metrics::counter!(FRAMES),
            decisions: metrics::counter!(DECISIONS),
            duration: metrics::histogram!(FRAME_DURATION),
            latency: [
                latency(FramePath::Stream),
                latency(FramePath::Batch),
                latency(FramePath::Push),
            ],
        }
    })
}

/// One frame applied in `took`; `decision` when it was answered with a reward.
pub fn frame_applied(decision: bool, took: Duration) {
    let series = frame_series();
    series.frames.increment(1);
    if decision {
        series.decisions.increment(1);
    }
    series.duration.record(took.as_secs_f64());
}

/// How frames arrive, the values of the `path` label of [`frame_latency`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FramePath {
    Stream = 0,
    Batch = 1,
    Push = 2,
}

impl FramePath {
    const fn as_str(self) -> &'static str {
        match self {
            Self::Stream => "stream",
            Self::Batch => "batch",
            Self::Push => "push",
        }
    }
}

/// `frames` frames that arrived together were answered `took` after their message
/// arrived.
pub fn frame_latency(path: FramePath, frames: usize, took: Duration) {
    frame_series().latency[path as usize].record_many(took.as_secs_f64(), frames);
}

/// An affordance undefined on a frame, by the evaluator's kind.
pub fn affordance_error(kind: &'static str) {
    metrics::counter!(AFFORDANCE_ERRORS, "kind" => kind).increment(1);
}

/// A filter step whose weights all vanished.
pub fn degenerate_weights() {
    metrics::counter!(DEGENERATE_WEIGHTS).increment(1);
}

/// A call refused by authentication (`missing` or `invalid` credentials).
pub fn auth_failure(reason: &'static str) {
    metrics::counter!(AUTH_FAILURES, "reason" => reason).increment(1);
}

/// The canonical upper-snake name of a code (as grpc-go and Prometheus users expect).
pub fn code_label(code: tonic::Code) -> &'static str {
    use tonic::Code::*;
    match code {
        Ok => "OK",
        Cancelled => "CANCELLED",
        Unknown => "UNKNOWN",
        InvalidArgument => "INVALID_ARGUMENT",
        DeadlineExceeded => "DEADLINE_EXCEEDED",
        NotFound => "NOT_FOUND",
        AlreadyExists => "ALREADY_EXISTS",
        PermissionDenied => "PERMISSION_DENIED",
        ResourceExhausted => "RESOURCE_EXHAUSTED",
        FailedPrecondition => "FAILED_PRECONDITION",
        Aborted => "ABORTED",
        OutOfRange => "OUT_OF_RANGE",
        Unimplemented => "UNIMPLEMENTED",
        Internal => "INTERNAL",
        Unavailable => "UNAVAILABLE",
        DataLoss => "DATA_LOSS",
        Unauthenticated => "UNAUTHENTICATED",
    }
}

/// Serves `GET /metrics` on `listener` until `shutdown` fires, running the recorder's
/// upkeep (histogram buckets, idle series) in the background. Connections are held to
/// `deadlines`, and each request's headers must arrive within the handshake deadline.
pub async fn serve(
    listener: TcpListener,
    deadlines: Deadlines,
    shutdown: CancellationToken,
) -> std::io::Result<()> {
    let handle = handle();
    let upkeep = {
        let shutdown = shutdown.clone();
        tokio::spawn(async move {
            // The exporter keeps every histogram sample until upkeep folds it into the
            // buckets: at 250k frames a second, two samples a frame, each second of
            // delay holds 4 MB.
            let mut tick = tokio::time::interval(Duration::from_secs(1));
            loop {
                tokio::select! {
                    _ = tick.tick() => handle.run_upkeep(),
                    () = shutdown.cancelled() => break,
                }
            }
        })
    };
    let app = Router::new()
        .route("/metrics", get(render))
        .route("/", get(|| async { "t2reward metrics: GET /metrics\n" }));
    let mut http = auto::Builder::new(TokioExecutor::new());
    // A client trickling its request headers is cut off like one that sends nothing.
    http.http1()
        .timer(TokioTimer::new())
        .header_read_timeout(deadlines.handshake);
    let graceful = GracefulShutdown::new();
    loop {
        let tcp = tokio::select! {
            accepted = listener.accept() => match accepted {
                Ok((tcp, _)) => tcp,
                Err(error) => {
                    // Out of file descriptors and the like: back off, keep serving.
                    tracing::debug!(%error, "metrics port: accept failed");
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
            () = shutdown.cancelled() => break,
        };
        let io = TokioIo::new(Deadlined::new(tcp, deadlines));
        let service = TowerToHyperService::new(app.clone());
        let connection = graceful.watch(
            http.serve_connection_with_upgrades(io, service)
                .into_owned(),
        );
        tokio::spawn(async move {
            let _ = connection.await;
        });
    }
    // A scrape in progress finishes; idle kept-alive connections close now.
    let _ = tokio::time::timeout(Duration::from_secs(5), graceful.shutdown()).await;
    upkeep.abort();
    Ok(())
}

async fn render() -> impl IntoResponse {
    (
        [(
            header::CONTENT_TYPE,
            "text/plain; version=0.0.4; charset=utf-8",
        )],
        handle().render(),
    )
}
