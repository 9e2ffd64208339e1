//! The real `t2reward` binary as a child process: `serve` on ephemeral loopback
//! ports with JSON logs, returned once its log says where it listens.

use std::process::{Output, Stdio};

use tokio::io::{AsyncBufReadExt, BufReader, Lines};
use tokio::process::{Child, ChildStderr, Command};

/// A running `t2reward serve`; its later log lines go to the test's stderr.
pub struct ServedBinary {
    pub child: Child,
    pub grpc_addr: String,
    pub metrics_addr: String,
}

/// The log lines a child writes to stderr.
pub type LogLines = Lines<BufReader<ChildStderr>>;

/// `binary serve` on ephemeral loopback ports with logs in `log_format` and `env` added
/// to this process's environment, and its log lines.
pub fn spawn(binary: &str, log_format: &str, env: &[(&str, &str)]) -> (Child, LogLines) {
    let mut child = Command::new(binary)
        .args(["serve", "--grpc-addr", "127.0.0.1:0"])
        .args(["--metrics-addr", "127.0.0.1:0", "--log-format", log_format])
        .envs(env.iter().copied())
        .env("NO_COLOR", "1")
        .stdin(Stdio::null())
        .stderr(Stdio::piped())
        .kill_on_drop(true)
        .spawn()
        .unwrap();
    let lines = BufReader::new(child.stderr.take().unwrap()).lines();
    (child, lines)
}

/// `binary` run with `args` and `env` to its exit, which must come within 30 s.
pub async fn run_to_exit(binary: &str, args: &[&str], env: &[(&str, &str)]) -> Output {
    let output = Command::new(binary)
        .args(args)
        .envs(env.iter().copied())
        .stdin(Stdio::null())
        .kill_on_drop(true)
        .output();
    tokio::time::timeout(std::time::Duration::from_secs(30), output)
        .await
        .expect("the binary exits")
        .unwrap()
}

impl ServedBinary {
    /// Starts `binary serve` with `env` added to this process's environment.
    pub async fn start(binary: &str, env: &[(&str, &str)]) -> Self {
        let (child, mut lines) = spawn(binary, "json", env);
        let (grpc_addr, metrics_addr) = loop {
            let Some(line) = lines.next_line().await.unwrap() else {
                panic!("the server exited before it served");
            };
            let Ok(event) = serde_json::from_str::<serde_json::Value>(&line) else {
                continue;
            };
            if event["message"] == "t2reward serving" {
                break (
                    event["grpc_addr"].as_str().unwrap().to_owned(),
                    event["metrics_addr"].as_str().unwrap().to_owned(),
                );
            }
        };
        tokio::spawn(async move {
            while let Ok(Some(line)) = lines.next_line().await {
                eprintln!("server: {line}");
            }
        });
        Self {
            child,
            grpc_addr,
            metrics_addr,
        }
    }

    /// Sends SIGTERM, as a container runtime stops the server.
    pub async fn sigterm(&self) {
        let pid = self.child.id().unwrap().to_string();
        let sent = Command::new("kill")
            .args(["-TERM", &pid])
            .status()
            .await
            .unwrap();
        assert!(sent.success(), "kill -TERM {pid}: {sent:?}");
    }
}
