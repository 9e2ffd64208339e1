//! The server's own account of frame latency: the `t2reward_frame_seconds` histogram on
//! its `/metrics`, scraped before and after the run, so that a tail can be put on the
//! server (time from a frame's message arriving to its reply going out), or else on the
//! client or the machine.

use std::collections::BTreeMap;

use anyhow::Context;
use serde::Serialize;
use tokio::io::{AsyncReadExt, AsyncWriteExt};

use crate::loopback::loopback_addr;

const SERIES: &str = "t2reward_frame_seconds_bucket";

/// Cumulative bucket counts of one `path` label, by upper bound in seconds.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Buckets(BTreeMap<u64, u64>);

/// Quantiles of the frames the run added to the histogram, interpolated within the
/// histogram's buckets as Prometheus's `histogram_quantile` does.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ServerLatency {
    /// The `path` label: stream, batch or push.
    pub path: String,
    pub count: u64,
    pub p50_us: f64,
    pub p90_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
}

/// GET /metrics at `addr` (loopback host:port): the body.
pub async fn scrape(addr: &str) -> anyhow::Result<String> {
    let addr = loopback_addr(addr)?;
    let mut stream = tokio::net::TcpStream::connect(addr)
        .await
        .with_context(|| format!("connecting to the metrics endpoint {addr}"))?;
    stream
        .write_all(b"GET /metrics HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\n\r\n")
        .await?;
    let mut response = String::new();
    stream.read_to_string(&mut response).await?;
    anyhow::ensure!(
        response.starts_with("HTTP/1.1 200"),
        "GET /metrics at {addr}: {}",
        response.lines().next().unwrap_or("no answer")
    );
    Ok(response)
}

/// The histogram's buckets for `path` on a scraped page (empty when absent).
pub fn buckets(page: &str, path: &str) -> Buckets {
    let label = format!("path=\"{path}\"");
    let mut out = BTreeMap::new();
    for line in page.lines().filter(|l| l.starts_with(SERIES)) {
        let Some((labels, value)) = line[SERIES.len()..].rsplit_once(' ') else {
            continue;
        };
        if !labels.contains(&label) {
            continue;
        }
        let le = labels
            .split("le=\"")
            .nth(1)
            .and_then(|rest| rest.split('"').next());
        let bound = match le {
            Some("+Inf") => f64::INFINITY,
            Some(number) => match number.parse::<f64>() {
                Ok(bound) => bound,
                Err(_) => continue,
            },
            None => continue,
        };
        if let Ok(count) = value.trim().parse::<f64>() {
            out.insert(bound.to_bits(), count as u64);
        }
    }
    Buckets(out)
}

/// The frames between two scrapes, as quantiles; `None` when none were recorded.
pub fn between(before: &Buckets, after: &Buckets, path: &str) -> Option<ServerLatency> {
    // Upper bounds in ascending order (positive floats order as their bits do).
    let counts: Vec<(f64, u64)> = after
        .0
        .iter()
        .map(|(&bits, &count)| {
            let earlier = before.0.get(&bits).copied().unwrap_or(0);
            (f64::from_bits(bits), count.saturating_sub(earlier))
        })
        .collect();
    let total = counts.last()?.1;
    if total == 0 {
        return None;
    }
    let quantile = |q: f64| -> f64 {
        let rank = q * total as f64;
        let mut lower = (0.0, 0u64);
        for &(bound, cumulative) in &counts {
            if cumulative as f64 >= rank {
                if bound.is_infinite() {
                    // Beyond the last finite bucket: its bound is all that is known.
                    return lower.0 * 1e6;
                }
                let inside = (cumulative - lower.1) as f64;
                let share = if inside > 0.0 {
                    (rank - lower.1 as f64) / inside
                } else {
                    1.0
                };
                return (lower.0 + (bound - lower.0) * share) * 1e6;
            }
            lower = (bound, cumulative);
        }
        lower.0 * 1e6
    };
    Some(ServerLatency {
        path: path.to_owned(),
        count: total,
        p50_us: quantile(0.5),
        p90_us: quantile(0.9),
        p99_us: quantile(0.99),
        p999_us: quantile(0.999),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn page(counts: [u64; 4]) -> String {
        format!(
            "# TYPE t2reward_frame_seconds histogram\n\
             t2reward_frame_seconds_bucket{{path=\"batch\",le=\"0.001\"}} {}\n\
             t2reward_frame_seconds_bucket{{path=\"batch\",le=\"0.002\"}} {}\n\
             t2reward_frame_seconds_bucket{{path=\"batch\",le=\"0.005\"}} {}\n\
             t2reward_frame_seconds_bucket{{path=\"batch\",le=\"+Inf\"}} {}\n\
             t2reward_frame_seconds_bucket{{path=\"stream\",le=\"+Inf\"}} 7\n",
            counts[0], counts[1], counts[2], counts[3]
        )
    }

    #[test]
    fn quantiles_interpolate_within_the_runs_own_counts() {
        let before = buckets(&page([10, 10, 10, 10]), "batch");
        // The run added 100 frames: 50 under 1 ms, 40 in 1-2 ms, 9 in 2-5 ms, 1 beyond.
        let after = buckets(&page([60, 100, 109, 110]), "batch");
        let l = between(&before, &after, "batch").unwrap();
        assert_eq!(l.count, 100);
        assert!((l.p50_us - 1000.0).abs() < 1e-6, "{l:?}");
        assert!((l.p90_us - 2000.0).abs() < 1e-6, "{l:?}");
        assert!((l.p99_us - 5000.0).abs() < 1e-6, "{l:?}");
        assert!(
            (l.p999_us - 5000.0).abs() < 1e-6,
            "beyond the last bound: {l:?}"
        );
        assert_eq!(between(&before, &before, "batch"), None);
        assert_eq!(
            between(&Buckets::default(), &buckets(&page([0; 4]), "push"), "push"),
            None
        );
    }
}
