//! A backend that keeps failing opens its circuit breaker: later setups fail at once
//! with UNAVAILABLE and send nothing; after the cool-down one trial request (no
//! retries) decides whether the breaker closes again or stays open.

use crate::common;

use std::sync::Arc;
use std::time::Duration;

use common::scene;
use common::tally::Tally;
use t2reward_fake_vlm::{FakeVlm, Fault};
use t2reward_vlm::circuit_breaker::BreakerConfig;
use t2reward_vlm::error::{ErrorKind, SetupError, VlmError};
use t2reward_vlm::planner::SetupPlanner;
use t2reward_vlm::stage::Stage;

/// Long enough that the steps between opening the breaker and checking it is open
/// finish within it, even on a loaded machine.
const COOL_DOWN: Duration = Duration::from_secs(1);

/// A fake VLM and a planner over it, whose breaker two failed requests (each after
/// one retry) open for [`COOL_DOWN`].
async fn fake_vlm_and_breaker() -> (FakeVlm, Arc<dyn SetupPlanner>) {
    common::fake_vlm_planner_with(|c| {
        c.retries = 1;
        c.breaker = BreakerConfig {
            failures: 2,
            window: Duration::from_secs(60),
            cool_down: COOL_DOWN,
        };
    })
    .await
}

/// [`fake_vlm_and_breaker`], the breaker opened by two setups in an outage (which
/// goes on).
async fn opened_breaker() -> (FakeVlm, Arc<dyn SetupPlanner>) {
    let (vlm, planner) = fake_vlm_and_breaker().await;
    vlm.script(|s| s.outage = Some(Fault::Status(500)));
    for _ in 0..2 {
        let err = planner.plan(&scene::request()).await.unwrap_err();
        assert!(
            err.to_string().contains("HTTP 500 after 2 attempt(s)"),
            "{err}"
        );
    }
    assert_eq!(vlm.requests(), 4, "two requests of two attempts each");
    (vlm, planner)
}

fn is_circuit_open(err: &SetupError) -> bool {
    matches!(
        err,
        SetupError::Backend {
            source: VlmError::CircuitOpen { .. },
            ..
        }
    )
}

#[tokio::test]
async fn an_open_breaker_fails_fast_without_sending() {
    let (vlm, planner) = opened_breaker().await;
    let request = scene::request();

    let setups = (0..20).map(|_| planner.plan(&request));
    for result in futures::future::join_all(setups).await {
        let err = result.unwrap_err();
        assert!(is_circuit_open(&err), "{err}");
        assert_eq!(err.kind(), ErrorKind::Unavailable);
        assert_eq!(err.stage(), Stage::Objects);
        let message = err.to_string();
        assert!(
            message.contains("circuit breaker is open after 2 consecutive"),
            "{message}"
        );
    }
    assert_eq!(vlm.requests(), 4, "no request reached the dead VLM");
}

#[tokio::test]
async fn after_the_cool_down_a_good_answer_closes_it() {
    let (vlm, planner) = opened_breaker().await;
    let request = scene::request();
    vlm.script(|s| s.outage = None);
    assert!(is_circuit_open(&planner.plan(&request).await.unwrap_err()));

    tokio::time::sleep(COOL_DOWN + Duration::from_millis(50)).await;
    let outcome = planner.plan(&request).await.unwrap();
    assert_eq!(outcome.plan.subgoals.len(), 3);
    // The trial and the rest of the setup: the 12 queries of a full plan.
    assert_eq!(vlm.requests(), 4 + 12);
}

#[tokio::test]
async fn a_failed_trial_keeps_it_open_for_another_cool_down() {
    let (vlm, planner) = opened_breaker().await;
    let request = scene::request();

    tokio::time::sleep(COOL_DOWN + Duration::from_millis(50)).await;
    let trial = planner.plan(&request).await.unwrap_err();
    assert!(
        trial.to_string().contains("HTTP 500 after 1 attempt(s)"),
        "the trial is not retried: {trial}"
    );
    assert_eq!(vlm.requests(), 5);
    let err = planner.plan(&request).await.unwrap_err();
    assert!(is_circuit_open(&err), "{err}");
    assert_eq!(vlm.requests(), 5);
}

#[tokio::test]
async fn unreadable_answers_do_not_open_it() {
    let (vlm, planner) = fake_vlm_and_breaker().await;
    vlm.script(|s| s.outage = Some(Fault::NotJson));
    let request = scene::request();
    for _ in 0..4 {
        let err = planner.plan(&request).await.unwrap_err();
        assert_eq!(err.kind(), ErrorKind::Internal, "{err}");
        assert!(!is_circuit_open(&err));
    }
    assert_eq!(vlm.requests(), 4, "malformed answers are not retried");
}

#[tokio::test]
async fn zero_failures_turns_it_off() {
    let (vlm, planner) = common::fake_vlm_planner_with(|c| {
        c.retries = 0;
        c.breaker.failures = 0;
    })
    .await;
    vlm.script(|s| s.outage = Some(Fault::Status(503)));
    let request = scene::request();
    for _ in 0..8 {
        let err = planner.plan(&request).await.unwrap_err();
        assert!(!is_circuit_open(&err), "{err}");
    }
    assert_eq!(vlm.requests(), 8);
}

#[tokio::test]
async fn opens_and_states_are_recorded_per_backend() {
    let tally = Tally::default();
    // The test runtime is single-threaded: the thread-local recorder sees every task.
    let _guard = metrics::set_default_local_recorder(&tally);
    let (vlm, planner) = opened_breaker().await;
    let request = scene::request();
    planner.plan(&request).await.unwrap_err();
    vlm.script(|s| s.outage = None);
    tokio::time::sleep(COOL_DOWN + Duration::from_millis(50)).await;
    planner.plan(&request).await.unwrap();

    let counters = tally.counts();
    assert_eq!(
        counters.get("t2reward_vlm_breaker_opens_total{backend=openai}"),
        Some(&1)
    );
    assert_eq!(
        counters
            .get("t2reward_vlm_queries_total{backend=openai,outcome=circuit_open,stage=objects}"),
        Some(&1)
    );
    let gauges = tally.gauges();
    assert_eq!(
        gauges.get("t2reward_vlm_breaker_state{backend=openai}"),
        Some(&vec![0.0, 2.0, 1.0, 0.0]),
        "closed, open, half-open, closed: {gauges:?}"
    );
}
