//! `/metrics`, scraped over HTTP like Prometheus does, carries the episode, frame and
//! RPC series after calls. (With mismatched `metrics` crate versions the recorder
//! would be a different global and this page would be empty.)

use crate::common;
use crate::common::Served as _;
use crate::common::served_binary::ServedBinary;

use t2reward_proto::v1 as pb;

fn value_of(page: &str, series: &str) -> f64 {
    page.lines()
        .find(|line| line.starts_with(series) && line[series.len()..].starts_with(' '))
        .and_then(|line| line.rsplit(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("{series} not in\n{page}"))
}

#[tokio::test]
async fn metrics_count_episodes_frames_and_calls() {
    // The real binary in its own process, whose metrics count this test's calls only.
    let server = ServedBinary::start(env!("CARGO_BIN_EXE_t2reward"), &[]).await;
    let mut client = common::client(&server).await;
    let id = common::open_inside(&mut client, 5).await;
    let frames: Vec<pb::Frame> = (0..10).map(common::moving_frame).collect();
    let pushed = common::push(&mut client, &id, frames).await.unwrap();
    assert_eq!(pushed.updates.len(), 2, "frames 4 and 9 are decisions");
    let _ = client
        .get_episode(common::get_request(&"0".repeat(32)))
        .await;
    // One StepBatch message of three frames, one of them a decision.
    let batch = pb::StepBatchRequest {
        frames: (10..13)
            .map(|i| pb::EpisodeFrame {
                episode_id: id.clone(),
                frame: Some(pb::Frame {
                    decision: i == 12,
                    ..common::moving_frame(i)
                }),
            })
            .collect(),
    };
    let mut replies = client
        .step_batch(tokio_stream::iter([batch]))
        .await
        .unwrap()
        .into_inner();
    let reply = replies.message().await.unwrap().unwrap();
    assert_eq!(reply.results.len(), 3);
    assert!(
        replies.message().await.unwrap().is_none(),
        "the stream ends OK"
    );

    let page = common::scrape(&server).await;
    assert_eq!(value_of(&page, "t2reward_episodes_opened_total"), 1.0);
    assert_eq!(value_of(&page, "t2reward_episodes_active"), 1.0);
    assert_eq!(value_of(&page, "t2reward_episodes_limit"), 10_000.0);
    assert_eq!(value_of(&page, "t2reward_frames_total"), 13.0);
    assert_eq!(value_of(&page, "t2reward_decisions_total"), 3.0);
    // Received to answered, per frame, by the path it came on.
    assert_eq!(
        value_of(&page, r#"t2reward_frame_seconds_count{path="push"}"#),
        10.0
    );
    assert_eq!(
        value_of(&page, r#"t2reward_frame_seconds_count{path="batch"}"#),
        3.0
    );
    assert_eq!(
        value_of(
            &page,
            r#"t2reward_rpc_duration_seconds_count{method="StepBatch",code="OK"}"#
        ),
        1.0
    );
    assert_eq!(
        value_of(
            &page,
            r#"t2reward_rpc_duration_seconds_count{method="OpenEpisode",code="OK"}"#
        ),
        1.0
    );
    assert_eq!(
        value_of(
            &page,
            r#"t2reward_rpc_duration_seconds_count{method="PushFrames",code="OK"}"#
        ),
        1.0
    );
    assert_eq!(
        value_of(
            &page,
            r#"t2reward_rpc_duration_seconds_count{method="GetEpisode",code="NOT_FOUND"}"#
        ),
        1.0
    );
    assert!(
        page.contains("# TYPE t2reward_rpc_duration_seconds histogram"),
        "{page}"
    );
    // Every series carries HELP text.
    for series in page.lines().filter_map(|l| l.strip_prefix("# TYPE ")) {
        let name = series.split(' ').next().unwrap();
        assert!(
            page.contains(&format!("# HELP {name} ")),
            "{name} has no HELP in\n{page}"
        );
    }

    common::close_summary(&mut client, &id).await;
    let page = common::scrape(&server).await;
    assert_eq!(
        value_of(&page, r#"t2reward_episodes_closed_total{reason="closed"}"#),
        1.0
    );
    assert_eq!(value_of(&page, "t2reward_episodes_active"), 0.0);
    server.stop().await;
}
