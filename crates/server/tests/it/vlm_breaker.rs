//! A dead VLM (hung: every request times out) opens the backend's circuit breaker
//! after two failed setups; then setups fail fast with UNAVAILABLE and none of them
//! reaches the VLM, the breaker's state shows on /metrics, the server stays healthy,
//! and after the cool-down a setup goes through again.

use crate::common;

use std::time::Duration;

use common::vlm_scene::VlmScene;
use t2reward_fake_vlm::Fault;
use tonic::Code;

/// Long enough for the checks made while the breaker is open, on a loaded machine.
const COOL_DOWN: Duration = Duration::from_secs(3);

fn breaker_state(page: &str) -> Option<&str> {
    page.lines()
        .find_map(|l| l.strip_prefix("t2reward_vlm_breaker_state{backend=\"openai\"} "))
}

#[tokio::test]
async fn a_dead_vlm_opens_the_breaker_and_setups_fail_fast() {
    // The real binary in its own process: the breaker's series are process-wide, and
    // other tests' servers in this process have breakers of the same backend.
    let mut scene = VlmScene::served(&[
        ("T2REWARD_VLM__TIMEOUT", "300ms".into()),
        (
            "T2REWARD_VLM__BREAKER__COOL_DOWN",
            format!("{}s", COOL_DOWN.as_secs()),
        ),
    ])
    .await;
    assert_eq!(
        breaker_state(&common::scrape(&scene.server).await),
        Some("0")
    );
    scene
        .vlm
        .script(|s| s.outage = Some(Fault::Slow(Duration::from_secs(600))));
    for _ in 0..2 {
        let message = scene
            .open_fails(
                Duration::from_secs(20),
                Code::DeadlineExceeded,
                "setup_deadline_exceeded",
            )
            .await;
        assert!(
            message.contains("stage objects: openai did not answer within 300ms (3 attempt(s))"),
            "{message}"
        );
    }
    assert_eq!(scene.vlm.requests(), 6, "two setups of three attempts each");
    assert_eq!(
        breaker_state(&common::scrape(&scene.server).await),
        Some("2")
    );

    // Open now: many setups at once fail with UNAVAILABLE and none reaches the VLM.
    let episode = common::place_same_color_episode();
    let opens = (0..16).map(|_| {
        let mut client = scene.client.clone();
        let request = common::with_deadline(episode.clone(), Duration::from_secs(20));
        async move { client.open_episode(request).await.unwrap_err() }
    });
    for status in futures::future::join_all(opens).await {
        let open = "its circuit breaker is open after 2 consecutive failed request(s)";
        common::assert_status(&status, Code::Unavailable, open);
    }
    assert_eq!(
        scene.vlm.requests(),
        6,
        "no request piled up on the dead VLM"
    );
    let page = common::scrape(&scene.server).await;
    assert!(
        page.contains("t2reward_vlm_breaker_opens_total{backend=\"openai\"} 1"),
        "{page}"
    );

    scene.assert_healthy_after_recovery(COOL_DOWN).await;
}
