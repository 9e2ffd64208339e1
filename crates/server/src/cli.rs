//! The `t2reward` command line. Its shape is a contract that the README, the deploy
//! files and the tests rely on: `t2reward serve [...]`, `t2reward health [--addr A]`,
//! `t2reward relabel --input F --output F`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::{Args, Parser, Subcommand};

use crate::config::{Config, FlagOverrides};

#[derive(Debug, Parser)]
#[command(
    name = "t2reward",
    version,
    about = "Temporally consistent rewards for robot manipulation from a VLM and a particle filter."
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Serve the gRPC API, health, reflection and Prometheus metrics.
    Serve(ServeArgs),
    /// Ask a running server's health service; exit 0 when it is SERVING.
    Health(HealthArgs),
    /// Rewards for recorded trajectories, in-process: JSON Lines in, rewards and h_hat
    /// per frame out.
    Relabel(crate::relabel::RelabelArgs),
    /// Check or evaluate an affordance program.
    #[command(subcommand)]
    Affordance(crate::affordance_tool::AffordanceCommand),
}

#[derive(Debug, Args)]
pub struct ServeArgs {
    /// TOML configuration file (below environment and flags in precedence).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    #[command(flatten)]
    pub flags: FlagOverrides,
}

#[derive(Debug, Args)]
pub struct HealthArgs {
    /// The server's gRPC address, host:port or a URL.
    #[arg(long, default_value = "127.0.0.1:50051")]
    pub addr: String,
    /// Give up after this long.
    #[arg(long, default_value = "3s", value_parser = humantime_duration)]
    pub timeout: Duration,
    /// The service to ask about; empty means the server as a whole.
    #[arg(long, default_value = "")]
    pub service: String,
    /// Speak TLS, trusting this CA certificate (PEM).
    #[arg(long, value_name = "FILE")]
    pub tls_ca: Option<PathBuf>,
    /// The name to check the server's certificate against (default: the host of --addr).
    #[arg(long, value_name = "NAME")]
    pub tls_domain: Option<String>,
    /// Client certificate (PEM) for a server that asks for one (`tls.client_ca`).
    #[arg(long, value_name = "FILE", requires = "tls_key", requires = "tls_ca")]
    pub tls_cert: Option<PathBuf>,
    /// The client certificate's private key (PEM).
    #[arg(long, value_name = "FILE", requires = "tls_cert")]
    pub tls_key: Option<PathBuf>,
}

/// A humantime duration ("3s", "500ms") on the command line.
pub(crate) fn humantime_duration(text: &str) -> Result<Duration, String> {
    humantime_serde::re::humantime::parse_duration(text).map_err(|e| e.to_string())
}

/// Runs the command line; the process exits with the returned code.
pub fn run() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Affordance(command) => return crate::affordance_tool::run(command),
        Command::Relabel(args) => return crate::relabel::relabel(&args),
        Command::Serve(_) | Command::Health(_) => {}
    }
    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
    {
        Ok(runtime) => runtime,
        Err(error) => {
            eprintln!("t2reward: cannot start the async runtime: {error}");
            return ExitCode::FAILURE;
        }
    };
    let code = match cli.command {
        Command::Serve(args) => runtime.block_on(serve(args)),
        Command::Health(args) => runtime.block_on(crate::health::check(args)),
        Command::Affordance(command) => crate::affordance_tool::run(command),
        Command::Relabel(args) => crate::relabel::relabel(&args),
    };
    // The drain has had its time; work still on a blocking thread stops at its next
    // frame, and the process does not wait for anything longer than that.
    runtime.shutdown_timeout(EXIT_WAIT);
    code
}

/// How long the process waits, after the drain, for blocking work to notice it.
const EXIT_WAIT: std::time::Duration = std::time::Duration::from_millis(500);

async fn serve(args: ServeArgs) -> ExitCode {
    let config = match Config::load(args.config.as_deref(), &args.flags) {
        Ok(config) => config,
        Err(error) => {
            eprintln!("t2reward: {error}");
            return ExitCode::from(2);
        }
    };
    crate::telemetry::init_logging(config.log_format);
    tracing::info!(backend = ?config.vlm.backend, "configuration loaded");
    let bound = match crate::server::BoundServer::bind(config).await {
        Ok(bound) => bound,
        Err(error) => {
            tracing::error!(%error, "cannot start");
            return ExitCode::FAILURE;
        }
    };
    let handle = match bound.start() {
        Ok(handle) => handle,
        Err(error) => {
            tracing::error!(%error, "cannot start");
            return ExitCode::FAILURE;
        }
    };
    crate::server::termination_signal().await;
    tracing::info!("termination signal received");
    handle.shutdown().await;
    tracing::info!("stopped");
    ExitCode::SUCCESS
}
