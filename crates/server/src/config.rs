//! The server's configuration and its layering, all in one place:
//! built-in defaults < TOML file (`--config`) < environment (`T2REWARD_*`) < flags.
//!
//! Environment keys are the config keys upper-cased with `T2REWARD_` in front and `__`
//! between a section and its key: `T2REWARD_GRPC_ADDR`, `T2REWARD_EPISODES__MAX_OPEN`.
//! Durations are written as humantime strings ("30s", "10m").

use std::net::SocketAddr;
use std::path::Path;
use std::time::Duration;

use figment::Figment;
use figment::providers::{Env, Format, Serialized, Toml};
use serde::{Deserialize, Serialize};
use t2reward_vlm::config::{BackendKind, VlmConfig};

use crate::grpc::auth::AuthSettings;
use crate::limits::RequestLimits;

/// The top-level keys of the configuration, every section included: the environment
/// may set any of them. Other `T2REWARD_*` variables (the VLM API key, client-side
/// settings) are not configuration and are left alone.
fn config_keys() -> Vec<String> {
    match serde_json::to_value(Config::default()) {
        Ok(serde_json::Value::Object(map)) => map.keys().cloned().collect(),
        _ => Vec::new(),
    }
}

/// The shortest idle sweep: the sweep walks every episode, and a shorter period only
/// spends CPU on it.
const MIN_SWEEP_INTERVAL: Duration = Duration::from_millis(100);

/// Everything `t2reward serve` needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// Address the gRPC API, health and reflection listen on.
    pub grpc_addr: SocketAddr,
    /// Address of the Prometheus `/metrics` HTTP endpoint.
    pub metrics_addr: SocketAddr,
    /// Log line format.
    pub log_format: LogFormat,
    /// Episode limits and expiry.
    pub episodes: EpisodeSettings,
    /// Shutdown behaviour.
    pub shutdown: ShutdownSettings,
    /// The VLM that plans episodes (`rules`, the offline planner, by default).
    pub vlm: VlmConfig,
    /// Bounds on what one request may carry.
    pub limits: RequestLimits,
    /// Bearer-token authentication (off without tokens).
    pub auth: AuthSettings,
    /// TLS for the gRPC port (off without a certificate).
    pub tls: TlsSettings,
    /// The filter model of episodes whose request does not choose one.
    pub filter: FilterDefaults,
    /// Deadlines and bounds on client connections, both ports.
    pub connections: ConnectionSettings,
}

/// `[filter]`: what an episode's filter is when its request leaves it open. Every
/// other setting has its default in `t2reward_filter::FilterConfig` and is chosen per
/// episode in `FilterSettings`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FilterDefaults {
    /// `switching` (regime-switching motion, calibrated likelihood, h0 settled on the
    /// first frame) or `paper` (Algorithm 1 exactly).
    #[serde(with = "motion_name")]
    pub motion: t2reward_filter::MotionModel,
}

impl Default for FilterDefaults {
    fn default() -> Self {
        Self {
            motion: t2reward_filter::MotionModel::Switching,
        }
    }
}

/// `MotionModel` as its lower-case name in TOML and the environment.
mod motion_name {
    use serde::{Deserialize, Deserializer, Serializer, de::Error};
    use t2reward_filter::MotionModel;

    pub fn serialize<S: Serializer>(motion: &MotionModel, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(match motion {
            MotionModel::Paper => "paper",
            MotionModel::Switching => "switching",
        })
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<MotionModel, D::Error> {
        match String::deserialize(d)?.to_ascii_lowercase().as_str() {
            "paper" => Ok(MotionModel::Paper),
            "switching" => Ok(MotionModel::Switching),
            other => Err(D::Error::custom(format!(
                "unknown motion model {other:?}: expected \"switching\" or \"paper\""
            ))),
        }
    }
}

/// `[tls]`: PEM files for serving gRPC over TLS, optionally requiring client
/// certificates signed by `client_ca`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TlsSettings {
    pub cert: Option<std::path::PathBuf>,
    pub key: Option<std::path::PathBuf>,
    pub client_ca: Option<std::path::PathBuf>,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            grpc_addr: SocketAddr::from(([127, 0, 0, 1], 50051)),
            metrics_addr: SocketAddr::from(([127, 0, 0, 1], 9464)),
            log_format: LogFormat::Text,
            episodes: EpisodeSettings::default(),
            shutdown: ShutdownSettings::default(),
            vlm: VlmConfig::default(),
            limits: RequestLimits::default(),
            auth: AuthSettings::default(),
            tls: TlsSettings::default(),
            filter: FilterDefaults::default(),
            connections: ConnectionSettings::default(),
        }
    }
}

/// `[connections]`: what a connection must do to be kept, on both ports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ConnectionSettings {
    /// A new connection must have sent its first request bytes (the HTTP/2 preface, a
    /// TLS hello, an HTTP/1 request line) within this, or it is closed.
    #[serde(with = "humantime_serde")]
    pub handshake_timeout: Duration,
    /// The gRPC port pings a connection this often; a peer that does not answer within
    /// `keepalive_timeout` is dropped, and so is one that sends nothing for as long.
    #[serde(with = "humantime_serde")]
    pub keepalive_interval: Duration,
    #[serde(with = "humantime_serde")]
    pub keepalive_timeout: Duration,
    /// Streams (calls) one gRPC connection may have open at once; a client queues the
    /// rest.
    pub max_concurrent_streams: u32,
    /// A metrics connection that sends no request for this long is closed.
    #[serde(with = "humantime_serde")]
    pub metrics_idle_timeout: Duration,
}

impl Default for ConnectionSettings {
    fn default() -> Self {
        Self {
            handshake_timeout: Duration::from_secs(10),
            keepalive_interval: Duration::from_secs(30),
            keepalive_timeout: Duration::from_secs(20),
            max_concurrent_streams: 256,
            metrics_idle_timeout: Duration::from_secs(60),
        }
    }
}

/// How log lines are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum LogFormat {
    /// Human-readable lines.
    Text,
    /// One JSON object per line, for log collectors.
    Json,
}

/// Limits on open episodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EpisodeSettings {
    /// Episodes open at once (setups in progress included); more is RESOURCE_EXHAUSTED.
    pub max_open: usize,
    /// An episode without any call for this long is closed by the sweep.
    #[serde(with = "humantime_serde")]
    pub idle_timeout: Duration,
    /// How often the sweep looks for idle episodes.
    #[serde(with = "humantime_serde")]
    pub sweep_interval: Duration,
    /// How long the ids of closed and expired episodes are remembered, so that a late
    /// call is told why the episode is gone rather than only that it is unknown.
    #[serde(with = "humantime_serde")]
    pub remember_ended: Duration,
    /// Bound on an episode's setup when the client's call carries no deadline.
    #[serde(with = "humantime_serde")]
    pub setup_timeout: Duration,
}

impl Default for EpisodeSettings {
    fn default() -> Self {
        Self {
            max_open: 10_000,
            idle_timeout: Duration::from_secs(600),
            sweep_interval: Duration::from_secs(10),
            remember_ended: Duration::from_secs(3600),
            setup_timeout: Duration::from_secs(300),
        }
    }
}

/// What happens on SIGTERM / SIGINT.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ShutdownSettings {
    /// Time between turning health NOT_SERVING (and refusing new episodes) and telling
    /// open streams to stop, so load balancers can move actors away first.
    #[serde(with = "humantime_serde")]
    pub grace_period: Duration,
    /// Upper bound on the whole drain, grace period included: by then open calls have
    /// finished their in-flight frame or are cut off, and the process exits.
    #[serde(with = "humantime_serde")]
    pub drain_timeout: Duration,
}

impl Default for ShutdownSettings {
    fn default() -> Self {
        Self {
            grace_period: Duration::ZERO,
            drain_timeout: Duration::from_secs(20),
        }
    }
}

/// The `serve` flags. Each is declared once, here: clap reads it from the command line
/// and, when given, it is serialized over every other layer under its config key.
#[derive(Debug, Clone, Default, Serialize, clap::Args)]
pub struct FlagOverrides {
    /// gRPC listen address [default: 127.0.0.1:50051]
    #[arg(long, value_name = "ADDR")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grpc_addr: Option<SocketAddr>,
    /// Prometheus /metrics listen address [default: 127.0.0.1:9464]
    #[arg(long, value_name = "ADDR")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub metrics_addr: Option<SocketAddr>,
    /// Log line format [default: text]
    #[arg(long, value_enum)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub log_format: Option<LogFormat>,
    #[command(flatten)]
    pub vlm: VlmFlags,
}

/// The `--vlm*` flags, the `[vlm]` keys they set.
#[derive(Debug, Clone, Default, Serialize, clap::Args)]
pub struct VlmFlags {
    /// VLM backend that plans episodes: rules (offline, no VLM), openai, anthropic,
    /// replay [default: rules]
    #[arg(long = "vlm", value_name = "BACKEND", value_parser = backend_kind)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub backend: Option<BackendKind>,
    /// VLM base URL (for openai: up to /v1).
    #[arg(long = "vlm-url", value_name = "URL")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub base_url: Option<String>,
    /// VLM model name.
    #[arg(long = "vlm-model", value_name = "MODEL")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model: Option<String>,
    /// Per-request VLM timeout, e.g. 60s.
    #[arg(long = "vlm-timeout", value_name = "DURATION", value_parser = crate::cli::humantime_duration)]
    #[serde(
        skip_serializing_if = "Option::is_none",
        with = "humantime_serde::option"
    )]
    pub timeout: Option<Duration>,
    /// Cassette file: replayed by `--vlm replay`, written with `--vlm-record`.
    #[arg(long = "vlm-cassette", value_name = "FILE")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cassette: Option<std::path::PathBuf>,
    /// Record every VLM answer into the cassette.
    #[arg(long = "vlm-record")]
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub record: bool,
}

fn backend_kind(text: &str) -> Result<BackendKind, String> {
    match text {
        "rules" => Ok(BackendKind::Rules),
        "openai" => Ok(BackendKind::Openai),
        "anthropic" => Ok(BackendKind::Anthropic),
        "replay" => Ok(BackendKind::Replay),
        other => Err(format!(
            "unknown backend {other:?}; expected rules, openai, anthropic or replay"
        )),
    }
}

/// A configuration that could not be read or does not make sense.
#[derive(Debug, thiserror::Error)]
pub enum ConfigLoadError {
    #[error("config file {path}: cannot be read: {source}")]
    Unreadable {
        path: String,
        source: std::io::Error,
    },
    #[error("configuration: {0}")]
    Invalid(#[from] Box<figment::Error>),
    #[error("configuration: {key}: {message}")]
    OutOfRange { key: &'static str, message: String },
}

impl Config {
    /// Layers the sources in order (defaults, file, the process environment, flags),
    /// then checks the values.
    pub fn load(file: Option<&Path>, flags: &FlagOverrides) -> Result<Self, ConfigLoadError> {
        Self::load_with_env(file, flags, Env::prefixed("T2REWARD_"))
    }

    /// [`Config::load`] with the environment source given, so tests need not touch the
    /// process environment.
    pub fn load_with_env(
        file: Option<&Path>,
        flags: &FlagOverrides,
        env: Env,
    ) -> Result<Self, ConfigLoadError> {
        let mut figment = Figment::from(Serialized::defaults(Config::default()));
        if let Some(path) = file {
            // Read it ourselves: figment treats a missing file as empty, but a named
            // config file that is not there is a mistake worth stopping for.
            let text =
                std::fs::read_to_string(path).map_err(|source| ConfigLoadError::Unreadable {
                    path: path.display().to_string(),
                    source,
                })?;
            figment = figment.merge(Toml::string(&text));
        }
        let keys = config_keys();
        let env = env.split("__").filter(move |key| {
            let key = key.as_str();
            let top = key.split(['.']).next().unwrap_or(key);
            keys.iter().any(|known| top.eq_ignore_ascii_case(known))
        });
        figment = figment.merge(env).merge(Serialized::defaults(flags));
        let config: Config = figment.extract().map_err(Box::new)?;
        config.validate()?;
        Ok(config)
    }

    fn validate(&self) -> Result<(), ConfigLoadError> {
        if self.episodes.max_open == 0 {
            return Err(ConfigLoadError::OutOfRange {
                key: "episodes.max_open",
                message: "must be at least 1".into(),
            });
        }
        let connections = &self.connections;
        for (key, value) in [
            (
                "connections.handshake_timeout",
                connections.handshake_timeout,
            ),
            (
                "connections.keepalive_interval",
                connections.keepalive_interval,
            ),
            (
                "connections.keepalive_timeout",
                connections.keepalive_timeout,
            ),
            (
                "connections.metrics_idle_timeout",
                connections.metrics_idle_timeout,
            ),
        ] {
            if value.is_zero() {
                return Err(ConfigLoadError::OutOfRange {
                    key,
                    message: "must be longer than 0s".into(),
                });
            }
        }
        if connections.max_concurrent_streams == 0 {
            return Err(ConfigLoadError::OutOfRange {
                key: "connections.max_concurrent_streams",
                message: "must be at least 1".into(),
            });
        }
        if self.episodes.sweep_interval < MIN_SWEEP_INTERVAL {
            return Err(ConfigLoadError::OutOfRange {
                key: "episodes.sweep_interval",
                message: format!(
                    "must be at least {}, got {}",
                    humantime_serde::re::humantime::format_duration(MIN_SWEEP_INTERVAL),
                    humantime_serde::re::humantime::format_duration(self.episodes.sweep_interval)
                ),
            });
        }
        if self.shutdown.grace_period > self.shutdown.drain_timeout {
            return Err(ConfigLoadError::OutOfRange {
                key: "shutdown.grace_period",
                message: format!(
                    "must not be longer than shutdown.drain_timeout ({}), got {}",
                    humantime_serde::re::humantime::format_duration(self.shutdown.drain_timeout),
                    humantime_serde::re::humantime::format_duration(self.shutdown.grace_period)
                ),
            });
        }
        if self.tls.cert.is_some() != self.tls.key.is_some() {
            return Err(ConfigLoadError::OutOfRange {
                key: "tls",
                message: "give both tls.cert and tls.key, or neither".into(),
            });
        }
        if self.tls.client_ca.is_some() && self.tls.cert.is_none() {
            return Err(ConfigLoadError::OutOfRange {
                key: "tls.client_ca",
                message: "client certificates need TLS: set tls.cert and tls.key".into(),
            });
        }
        if self.episodes.setup_timeout.is_zero() {
            return Err(ConfigLoadError::OutOfRange {
                key: "episodes.setup_timeout",
                message: "must be longer than zero".into(),
            });
        }
        if self.episodes.idle_timeout.is_zero() {
            return Err(ConfigLoadError::OutOfRange {
                key: "episodes.idle_timeout",
                message: "must be longer than zero".into(),
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    // figment's Jail returns its large error type by design.
    #![allow(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::result_large_err
    )]

    use super::*;

    #[test]
    fn defaults_hold_without_other_sources() {
        let config =
            Config::load_with_env(None, &FlagOverrides::default(), Env::prefixed("T2RNONE_"))
                .unwrap();
        assert_eq!(config, Config::default());
        assert_eq!(config.grpc_addr.to_string(), "127.0.0.1:50051");
        assert_eq!(config.metrics_addr.to_string(), "127.0.0.1:9464");
    }

    #[test]
    fn each_layer_overrides_the_one_below() {
        figment::Jail::expect_with(|jail| {
            jail.create_file(
                "t2reward.toml",
                r#"
                grpc_addr = "127.0.0.1:6000"
                metrics_addr = "127.0.0.1:6001"
                log_format = "json"
                [episodes]
                max_open = 7
                idle_timeout = "90s"
                "#,
            )?;
            jail.set_env("T2RLAYER_METRICS_ADDR", "127.0.0.1:7001");
            jail.set_env("T2RLAYER_EPISODES__MAX_OPEN", "8");
            jail.set_env("T2RLAYER_VLM_API_KEY", "not-config");
            let flags = FlagOverrides {
                log_format: Some(LogFormat::Text),
                ..FlagOverrides::default()
            };
            let config = Config::load_with_env(
                Some(Path::new("t2reward.toml")),
                &flags,
                Env::prefixed("T2RLAYER_"),
            )
            .unwrap();
            assert_eq!(
                config.grpc_addr.to_string(),
                "127.0.0.1:6000",
                "file beats default"
            );
            assert_eq!(
                config.metrics_addr.to_string(),
                "127.0.0.1:7001",
                "env beats file"
            );
            assert_eq!(config.episodes.max_open, 8, "env beats file in a section");
            assert_eq!(config.episodes.idle_timeout, Duration::from_secs(90));
            assert_eq!(config.log_format, LogFormat::Text, "flag beats file");
            Ok(())
        });
    }

    #[test]
    fn unknown_file_keys_and_bad_values_are_errors() {
        figment::Jail::expect_with(|jail| {
            jail.create_file("typo.toml", "grpc_adr = \"127.0.0.1:1\"\n")?;
            let err = Config::load_with_env(
                Some(Path::new("typo.toml")),
                &FlagOverrides::default(),
                Env::prefixed("T2RTYPO_"),
            )
            .unwrap_err();
            assert!(err.to_string().contains("grpc_adr"), "{err}");

            jail.create_file("zero.toml", "[episodes]\nmax_open = 0\n")?;
            let err = Config::load_with_env(
                Some(Path::new("zero.toml")),
                &FlagOverrides::default(),
                Env::prefixed("T2RZERO_"),
            )
            .unwrap_err();
            assert!(err.to_string().contains("episodes.max_open"), "{err}");
            Ok(())
        });
    }

    /// The configuration with `vars` (without their prefix) as the only environment.
    fn from_env(vars: &[(&str, &str)]) -> Config {
        let mut config = None;
        figment::Jail::expect_with(|jail| {
            for (key, value) in vars {
                jail.set_env(format!("T2RSECTION_{key}"), value);
            }
            config = Some(
                Config::load_with_env(
                    None,
                    &FlagOverrides::default(),
                    Env::prefixed("T2RSECTION_"),
                )
                .unwrap(),
            );
            Ok(())
        });
        config.unwrap()
    }

    #[test]
    fn every_section_is_a_key_the_environment_reaches() {
        let mut keys = config_keys();
        keys.sort();
        assert_eq!(
            keys,
            [
                "auth",
                "connections",
                "episodes",
                "filter",
                "grpc_addr",
                "limits",
                "log_format",
                "metrics_addr",
                "shutdown",
                "tls",
                "vlm"
            ],
            "a new section needs its environment test below"
        );
    }

    #[test]
    fn top_level_keys_come_from_the_environment() {
        let config = from_env(&[
            ("GRPC_ADDR", "127.0.0.1:6100"),
            ("METRICS_ADDR", "127.0.0.1:6101"),
            ("LOG_FORMAT", "json"),
        ]);
        assert_eq!(config.grpc_addr.to_string(), "127.0.0.1:6100");
        assert_eq!(config.metrics_addr.to_string(), "127.0.0.1:6101");
        assert_eq!(config.log_format, LogFormat::Json);
    }

    #[test]
    fn episodes_come_from_the_environment() {
        let config = from_env(&[
            ("EPISODES__MAX_OPEN", "12"),
            ("EPISODES__SETUP_TIMEOUT", "45s"),
        ]);
        assert_eq!(config.episodes.max_open, 12);
        assert_eq!(config.episodes.setup_timeout, Duration::from_secs(45));
    }

    #[test]
    fn shutdown_comes_from_the_environment() {
        let config = from_env(&[("SHUTDOWN__GRACE_PERIOD", "3s")]);
        assert_eq!(config.shutdown.grace_period, Duration::from_secs(3));
    }

    #[test]
    fn vlm_comes_from_the_environment_nested_sections_too() {
        let config = from_env(&[
            ("VLM__BACKEND", "openai"),
            ("VLM__BASE_URL", "http://127.0.0.1:9/v1"),
            ("VLM__BREAKER__FAILURES", "9"),
            // Not configuration: the API key is read where the backend is built.
            ("VLM_API_KEY", "secret"),
        ]);
        assert_eq!(config.vlm.backend, BackendKind::Openai);
        assert_eq!(
            config.vlm.base_url.as_deref(),
            Some("http://127.0.0.1:9/v1")
        );
        assert_eq!(config.vlm.breaker.failures, 9);
    }

    #[test]
    fn limits_come_from_the_environment() {
        let config = from_env(&[
            ("LIMITS__MAX_TASK_BYTES", "100"),
            ("LIMITS__MAX_IMAGE_PIXELS", "4096"),
        ]);
        assert_eq!(config.limits.max_task_bytes, 100);
        assert_eq!(config.limits.max_image_pixels, 4096);
    }

    #[test]
    fn auth_comes_from_the_environment() {
        let config = from_env(&[
            ("AUTH__TOKENS", r#"["actor-a", "actor-b"]"#),
            ("AUTH__TOKEN_FILE", "/run/secrets/tokens"),
        ]);
        assert_eq!(config.auth.tokens, ["actor-a", "actor-b"]);
        assert_eq!(
            config.auth.token_file.as_deref(),
            Some(Path::new("/run/secrets/tokens"))
        );
    }

    #[test]
    fn connections_come_from_the_environment() {
        let config = from_env(&[
            ("CONNECTIONS__HANDSHAKE_TIMEOUT", "3s"),
            ("CONNECTIONS__MAX_CONCURRENT_STREAMS", "64"),
        ]);
        assert_eq!(config.connections.handshake_timeout, Duration::from_secs(3));
        assert_eq!(config.connections.max_concurrent_streams, 64);
    }

    #[test]
    fn tls_comes_from_the_environment() {
        let config = from_env(&[
            ("TLS__CERT", "/etc/t2reward/cert.pem"),
            ("TLS__KEY", "/etc/t2reward/key.pem"),
        ]);
        assert_eq!(
            config.tls.cert.as_deref(),
            Some(Path::new("/etc/t2reward/cert.pem"))
        );
        assert_eq!(
            config.tls.key.as_deref(),
            Some(Path::new("/etc/t2reward/key.pem"))
        );
    }

    #[test]
    fn one_declaration_gives_the_flag_and_its_key() {
        use clap::Parser as _;
        let cli = crate::cli::Cli::try_parse_from([
            "t2reward",
            "serve",
            "--grpc-addr",
            "127.0.0.1:6200",
            "--vlm",
            "replay",
            "--vlm-timeout",
            "7s",
            "--vlm-cassette",
            "/tmp/answers.jsonl",
        ])
        .unwrap();
        let crate::cli::Command::Serve(args) = cli.command else {
            panic!("not serve");
        };
        let config = Config::load_with_env(None, &args.flags, Env::prefixed("T2RNONE_")).unwrap();
        assert_eq!(config.grpc_addr.to_string(), "127.0.0.1:6200");
        assert_eq!(config.vlm.backend, BackendKind::Replay);
        assert_eq!(config.vlm.timeout, Duration::from_secs(7));
        assert_eq!(
            config.vlm.cassette.as_deref(),
            Some(Path::new("/tmp/answers.jsonl"))
        );
        assert!(!config.vlm.record, "an absent switch leaves the key alone");
    }

    #[test]
    fn the_filter_model_is_switching_by_default_and_paper_from_file_or_env() {
        figment::Jail::expect_with(|jail| {
            let none = Env::prefixed("T2RFNONE_");
            let config = Config::load_with_env(None, &FlagOverrides::default(), none).unwrap();
            assert_eq!(
                config.filter.motion,
                t2reward_filter::MotionModel::Switching
            );

            jail.create_file("paper.toml", "[filter]\nmotion = \"paper\"\n")?;
            let config = Config::load_with_env(
                Some(Path::new("paper.toml")),
                &FlagOverrides::default(),
                Env::prefixed("T2RFFILE_"),
            )
            .unwrap();
            assert_eq!(config.filter.motion, t2reward_filter::MotionModel::Paper);

            jail.set_env("T2RFENV_FILTER__MOTION", "paper");
            let config =
                Config::load_with_env(None, &FlagOverrides::default(), Env::prefixed("T2RFENV_"))
                    .unwrap();
            assert_eq!(config.filter.motion, t2reward_filter::MotionModel::Paper);

            jail.create_file("bad.toml", "[filter]\nmotion = \"sticky\"\n")?;
            let err = Config::load_with_env(
                Some(Path::new("bad.toml")),
                &FlagOverrides::default(),
                Env::prefixed("T2RFBAD_"),
            )
            .unwrap_err();
            assert!(err.to_string().contains("sticky"), "{err}");
            Ok(())
        });
    }

    #[test]
    fn a_missing_config_file_is_an_error() {
        let err = Config::load_with_env(
            Some(Path::new("/nonexistent/t2reward.toml")),
            &FlagOverrides::default(),
            Env::prefixed("T2RMISSING_"),
        )
        .unwrap_err();
        assert!(
            err.to_string().contains("/nonexistent/t2reward.toml"),
            "{err}"
        );
    }
}
