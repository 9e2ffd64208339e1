//! Call deadlines: how long a setup may take, from the call's `grpc-timeout` and the
//! configured bound, less the time kept for sending the answer.

use std::time::Duration;

use tokio::time::Instant;

/// When the setup must be done: the call's `grpc-timeout` if it has one (at most
/// `default`), else `default`, from now, less [`reply_margin`]. The transport cancels a
/// call whose `grpc-timeout` has passed (CANCELLED, "Timeout expired"), so the setup
/// must end a little earlier for its own DEADLINE_EXCEEDED, which names the stage, to
/// reach the client.
pub fn deadline<T>(request: &tonic::Request<T>, default: Duration) -> Instant {
    let budget = request
        .metadata()
        .get("grpc-timeout")
        .and_then(|value| value.to_str().ok())
        .and_then(parse_grpc_timeout)
        .map_or(default, |timeout| timeout.min(default));
    Instant::now() + budget.saturating_sub(reply_margin(budget))
}

/// The part of a call's time budget kept for sending the answer: a tenth, at most
/// 250 ms.
pub fn reply_margin(budget: Duration) -> Duration {
    (budget / 10).min(Duration::from_millis(250))
}

/// Parses the gRPC wire form of a timeout: up to 8 digits and a unit (H M S m u n).
fn parse_grpc_timeout(text: &str) -> Option<Duration> {
    let (digits, unit) = text.split_at(text.len().checked_sub(1)?);
    if digits.is_empty() || digits.len() > 8 {
        return None;
    }
    let value: u64 = digits.parse().ok()?;
    Some(match unit {
        "H" => Duration::from_secs(value.saturating_mul(3600)),
        "M" => Duration::from_secs(value.saturating_mul(60)),
        "S" => Duration::from_secs(value),
        "m" => Duration::from_millis(value),
        "u" => Duration::from_micros(value),
        "n" => Duration::from_nanos(value),
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grpc_timeouts_parse_in_every_unit() {
        assert_eq!(parse_grpc_timeout("2S"), Some(Duration::from_secs(2)));
        assert_eq!(
            parse_grpc_timeout("1500m"),
            Some(Duration::from_millis(1500))
        );
        assert_eq!(parse_grpc_timeout("3M"), Some(Duration::from_secs(180)));
        assert_eq!(parse_grpc_timeout("1H"), Some(Duration::from_secs(3600)));
        assert_eq!(parse_grpc_timeout("7u"), Some(Duration::from_micros(7)));
        assert_eq!(parse_grpc_timeout("9n"), Some(Duration::from_nanos(9)));
        for bad in ["", "S", "12", "123456789S", "5x", "-1S"] {
            assert_eq!(parse_grpc_timeout(bad), None, "{bad:?}");
        }
    }

    #[test]
    fn the_setup_ends_before_the_call_does() {
        assert_eq!(
            reply_margin(Duration::from_millis(1500)),
            Duration::from_millis(150)
        );
        assert_eq!(
            reply_margin(Duration::from_secs(300)),
            Duration::from_millis(250)
        );
        let mut request = tonic::Request::new(());
        request.set_timeout(Duration::from_secs(2));
        let before = Instant::now();
        let deadline = deadline(&request, Duration::from_secs(300));
        assert!(deadline <= Instant::now() + Duration::from_millis(1800));
        assert!(deadline >= before + Duration::from_millis(1800));
    }
}
