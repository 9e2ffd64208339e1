//! The running server: listeners bound first (so port 0 works and the real ports can
//! be reported), then the gRPC API, health, reflection and `/metrics` served until
//! shutdown. Shutdown drains: health turns NOT_SERVING, new calls are refused, open
//! streams finish their in-flight frame, then the process may exit.

use std::net::SocketAddr;
use std::sync::Arc;

use t2reward_proto::v1::reward_service_server::RewardServiceServer;
use tokio::net::TcpListener;
use tokio::task::JoinHandle;
use tokio_util::sync::CancellationToken;
use tonic_health::ServingStatus;
use tonic_health::server::HealthReporter;

use tonic::service::interceptor::InterceptedService;
use tonic::transport::server::TcpIncoming;
use tonic::transport::{Certificate, Identity, ServerTlsConfig};

use crate::config::{Config, ShutdownSettings, TlsSettings};
use crate::connection_deadlines::{Deadlined, Deadlines};
use crate::grpc::auth::{AuthError, BearerAuth};
use crate::grpc::rpc_accounting::RpcAccountingLayer;
use crate::grpc::service::{AppState, RewardApi};
use tokio_stream::StreamExt as _;

/// The gRPC service name health reports on, besides the overall "" entry.
const REWARD_SERVICE_NAME: &str = "t2reward.v1.RewardService";

/// HTTP/2 receive windows (see where they are set).
const CONNECTION_WINDOW: u32 = 2 * 1024 * 1024;
const STREAM_WINDOW: u32 = 64 * 1024;

/// Errors starting the server.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    #[error("cannot listen for gRPC on {addr}: {source}")]
    GrpcBind {
        addr: SocketAddr,
        source: std::io::Error,
    },
    #[error("cannot listen for metrics on {addr}: {source}")]
    MetricsBind {
        addr: SocketAddr,
        source: std::io::Error,
    },
    #[error("cannot build the reflection service: {0}")]
    Reflection(#[from] tonic_reflection::server::Error),
    #[error("VLM configuration: {0}")]
    Vlm(#[from] t2reward_vlm::config::VlmConfigError),
    #[error(transparent)]
    Auth(#[from] AuthError),
    #[error("TLS: {0}")]
    Tls(String),
}

/// A server with its listeners bound, not yet serving.
#[derive(Debug)]
pub struct BoundServer {
    config: Config,
    grpc: TcpListener,
    metrics: TcpListener,
}

impl BoundServer {
    /// Binds the gRPC and metrics listeners of `config`.
    pub async fn bind(config: Config) -> Result<Self, StartError> {
        let grpc = TcpListener::bind(config.grpc_addr)
            .await
            .map_err(|source| StartError::GrpcBind {
                addr: config.grpc_addr,
                source,
            })?;
        let metrics = TcpListener::bind(config.metrics_addr)
            .await
            .map_err(|source| StartError::MetricsBind {
                addr: config.metrics_addr,
                source,
            })?;
        Ok(Self {
            config,
            grpc,
            metrics,
        })
    }

    /// The address the gRPC listener is bound to (the real port when 0 was asked for).
    pub fn grpc_addr(&self) -> SocketAddr {
        self.grpc.local_addr().unwrap_or(self.config.grpc_addr)
    }

    /// The address of the metrics listener.
    pub fn metrics_addr(&self) -> SocketAddr {
        self.metrics
            .local_addr()
            .unwrap_or(self.config.metrics_addr)
    }

    /// Starts serving in the background and returns a handle to stop it.
    pub fn start(self) -> Result<ServerHandle, StartError> {
        let grpc_addr = self.grpc_addr();
        let metrics_addr = self.metrics_addr();
        let state = Arc::new(AppState::new(&self.config)?);

        let (health, health_service) = tonic_health::server::health_reporter();
        let reflection_v1 = tonic_reflection::server::Builder::configure()
            .register_encoded_file_descriptor_set(t2reward_proto::FILE_DESCRIPTOR_SET)
            .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
            .build_v1()?;
        // grpcurl 1.8 still asks for v1alpha only.
        let reflection_v1alpha = tonic_reflection::server::Builder::configure()
            .register_encoded_file_descriptor_set(t2reward_proto::FILE_DESCRIPTOR_SET)
            .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
            .build_v1alpha()?;
        let api = RewardServiceServer::from_arc(Arc::new(RewardApi::new(Arc::clone(&state))))
            .max_decoding_message_size(self.config.limits.max_message_bytes());
        let auth = BearerAuth::new(&self.config.auth)?;
        if auth.enabled() {
            tracing::info!("bearer-token authentication on");
        }
        let api = InterceptedService::new(api, auth);

        // The transport stops accepting when `stop_accepting` fires, which happens only
        // after health has turned NOT_SERVING and streams have been told to finish.
        let stop_accepting = CancellationToken::new();
        let mut builder = tonic::transport::Server::builder();
        if let Some(tls) = tls_config(&self.config.tls)? {
            builder = builder
                .tls_config(tls)
                .map_err(|e| StartError::Tls(e.to_string()))?;
            tracing::info!("TLS on");
        }
        let connections = &self.config.connections;
        let router = builder
            .http2_keepalive_interval(Some(connections.keepalive_interval))
            .http2_keepalive_timeout(Some(connections.keepalive_timeout))
            .max_concurrent_streams(Some(connections.max_concurrent_streams))
            // A stream whose client stops reading its rewards stops being read in turn,
            // and what it has sent waits in the connection's buffer. A small stream
            // window against a large connection window keeps that wait from using up
            // the connection's budget for small frames, which would close it for every
            // other stream with GOAWAY ENHANCE_YOUR_CALM.
            .initial_connection_window_size(CONNECTION_WINDOW)
            .initial_stream_window_size(STREAM_WINDOW)
            .layer(RpcAccountingLayer)
            .add_service(health_service)
            .add_service(reflection_v1)
            .add_service(reflection_v1alpha)
            .add_service(api);
        let grpc_task = {
            let stop = stop_accepting.clone();
            // Frames are small messages answered one by one: without TCP_NODELAY, Nagle
            // holds each reply back until the peer's delayed ACK (~40 ms).
            let deadlines = Deadlines {
                handshake: connections.handshake_timeout,
                // HTTP/2 pings find a silent peer.
                idle: None,
            };
            let incoming = TcpIncoming::from(self.grpc)
                .with_nodelay(Some(true))
                .map(move |accepted| accepted.map(|io| Deadlined::new(io, deadlines)));
            tokio::spawn(
                router
                    .serve_with_incoming_shutdown(incoming, async move { stop.cancelled().await }),
            )
        };
        let metrics_stop = CancellationToken::new();
        let metrics_deadlines = Deadlines {
            handshake: connections.handshake_timeout,
            idle: Some(connections.metrics_idle_timeout),
        };
        let metrics_task = tokio::spawn(crate::metrics::serve(
            self.metrics,
            metrics_deadlines,
            metrics_stop.clone(),
        ));
        let sweep_task = tokio::spawn(crate::grpc::service::sweep_idle(Arc::clone(&state)));

        let health_ready = health.clone();
        tokio::spawn(async move {
            health_ready
                .set_service_status("", ServingStatus::Serving)
                .await;
            health_ready
                .set_service_status(REWARD_SERVICE_NAME, ServingStatus::Serving)
                .await;
        });
        tracing::info!(%grpc_addr, %metrics_addr, "t2reward serving");

        let inner = Arc::new(HandleInner {
            stop_accepting,
            metrics_stop,
            health,
            settings: self.config.shutdown.clone(),
            state,
            tasks: tokio::sync::Mutex::new(Some(Tasks {
                grpc_task,
                metrics_task,
                sweep_task,
            })),
        });
        Ok(ServerHandle {
            grpc_addr,
            metrics_addr,
            inner,
        })
    }
}

#[derive(Debug)]
struct Tasks {
    grpc_task: JoinHandle<Result<(), tonic::transport::Error>>,
    metrics_task: JoinHandle<std::io::Result<()>>,
    sweep_task: JoinHandle<()>,
}

#[derive(Debug)]
struct HandleInner {
    stop_accepting: CancellationToken,
    metrics_stop: CancellationToken,
    health: HealthReporter,
    state: Arc<AppState>,
    settings: ShutdownSettings,
    tasks: tokio::sync::Mutex<Option<Tasks>>,
}

/// A running server. Cloning shares it; [`ServerHandle::shutdown`] is idempotent.
#[derive(Debug, Clone)]
pub struct ServerHandle {
    grpc_addr: SocketAddr,
    metrics_addr: SocketAddr,
    inner: Arc<HandleInner>,
}

impl ServerHandle {
    /// Where the gRPC API listens.
    pub fn grpc_addr(&self) -> SocketAddr {
        self.grpc_addr
    }

    /// Where `/metrics` listens.
    pub fn metrics_addr(&self) -> SocketAddr {
        self.metrics_addr
    }

    /// Drains and stops the server; returns when it has stopped. Calling it again (or
    /// concurrently) waits for the same stop.
    pub async fn shutdown(&self) {
        let mut tasks = self.inner.tasks.lock().await;
        let Some(Tasks {
            grpc_task,
            metrics_task,
            sweep_task,
        }) = tasks.take()
        else {
            return;
        };
        let settings = &self.inner.settings;
        let state = &self.inner.state;
        // The whole drain, grace period included, ends by this instant.
        let drain_ends = tokio::time::Instant::now() + settings.drain_timeout;
        tracing::info!(grace = ?settings.grace_period, "draining: health NOT_SERVING, no new episodes");
        self.inner
            .health
            .set_service_status("", ServingStatus::NotServing)
            .await;
        self.inner
            .health
            .set_service_status(REWARD_SERVICE_NAME, ServingStatus::NotServing)
            .await;
        state.draining.cancel();
        // Load balancers see NOT_SERVING and move new actors elsewhere while open
        // streams carry on.
        tokio::time::sleep(settings.grace_period).await;
        tracing::info!("stopping: open streams finish their frame and end");
        state.stopping.cancel();
        self.inner.stop_accepting.cancel();
        sweep_task.abort();

        let drained = tokio::time::timeout_at(drain_ends, grpc_task).await;
        match drained {
            Ok(Ok(Ok(()))) => tracing::info!("gRPC drained"),
            Ok(Ok(Err(error))) => tracing::warn!(%error, "gRPC transport ended with an error"),
            Ok(Err(error)) => tracing::warn!(%error, "gRPC task failed"),
            Err(_) => tracing::warn!(
                timeout = ?settings.drain_timeout,
                "drain timed out; stopping with calls still open"
            ),
        }
        let remaining = state.close_all();
        if remaining > 0 {
            tracing::info!(episodes = remaining, "episodes closed at shutdown");
        }
        self.inner.metrics_stop.cancel();
        let _ = metrics_task.await;
    }
}

/// The TLS setup of `settings`, if it names a certificate.
fn tls_config(settings: &TlsSettings) -> Result<Option<ServerTlsConfig>, StartError> {
    let (Some(cert), Some(key)) = (&settings.cert, &settings.key) else {
        return Ok(None);
    };
    // rustls reports a bad PEM file without its name; a file with no PEM block at all
    // (a path mix-up, a DER file) is caught here, where the name is known.
    let read = |path: &std::path::Path| {
        let pem =
            std::fs::read(path).map_err(|e| StartError::Tls(format!("{}: {e}", path.display())))?;
        if !pem.windows(11).any(|w| w == b"-----BEGIN ") {
            return Err(StartError::Tls(format!(
                "{}: no PEM block (a line \"-----BEGIN ...\") in it",
                path.display()
            )));
        }
        Ok(pem)
    };
    let mut tls = ServerTlsConfig::new().identity(Identity::from_pem(read(cert)?, read(key)?));
    if let Some(ca) = &settings.client_ca {
        tls = tls.client_ca_root(Certificate::from_pem(read(ca)?));
    }
    Ok(Some(tls))
}

/// Resolves on SIGINT or SIGTERM.
pub async fn termination_signal() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{SignalKind, signal};
        match signal(SignalKind::terminate()) {
            Ok(mut term) => {
                tokio::select! {
                    _ = term.recv() => {},
                    _ = tokio::signal::ctrl_c() => {},
                }
            }
            Err(_) => {
                let _ = tokio::signal::ctrl_c().await;
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
    }
}
