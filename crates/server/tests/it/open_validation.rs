//! OpenEpisode rejects what it cannot track with INVALID_ARGUMENT naming the field.

use crate::common;
use crate::common::Served as _;
use crate::common::served_binary::ServedBinary;

use t2reward_proto::v1 as pb;
use tonic::Code;

async fn rejected(
    client: &mut t2reward_proto::v1::reward_service_client::RewardServiceClient<
        tonic::transport::Channel,
    >,
    request: pb::OpenEpisodeRequest,
) -> String {
    let status = client.open_episode(request).await.unwrap_err();
    assert_eq!(status.code(), Code::InvalidArgument, "{}", status.message());
    status.message().to_owned()
}

#[tokio::test]
async fn bad_open_requests_name_their_field() {
    // The real binary in its own process, whose metrics count this test's calls only.
    let server = ServedBinary::start(env!("CARGO_BIN_EXE_t2reward"), &[]).await;
    let mut client = common::client(&server).await;

    let message = rejected(
        &mut client,
        pb::OpenEpisodeRequest {
            task: "  ".into(),
            ..common::inside_episode(1)
        },
    )
    .await;
    assert!(message.starts_with("task: must not be empty"), "{message}");

    let message = rejected(
        &mut client,
        pb::OpenEpisodeRequest {
            image_size: None,
            ..common::inside_episode(1)
        },
    )
    .await;
    assert!(
        message.starts_with("image: send the first frame"),
        "{message}"
    );

    let message = rejected(
        &mut client,
        pb::OpenEpisodeRequest {
            image: b"not an image".to_vec(),
            ..common::inside_episode(1)
        },
    )
    .await;
    assert!(message.starts_with("image:"), "{message}");

    let mut bad_program = common::inside_episode(1);
    bad_program.plan.as_mut().unwrap().affordances[0] =
        "def satisfied(boxes):\n    return shirnk(boxes[\"red bowl\"], 1, 1)\n".into();
    let message = rejected(&mut client, bad_program).await;
    assert!(
        message.starts_with("stage affordances: subgoal 0: 2:12: unknown function `shirnk`"),
        "{message}"
    );
    assert!(
        message.contains("the built-in functions are workspace() -> box; rect("),
        "{message}"
    );

    let mut bad_filter = common::inside_episode(1);
    bad_filter.filter.as_mut().unwrap().particles = Some(0);
    let message = rejected(&mut client, bad_filter).await;
    assert!(
        message.starts_with("filter.particles: expected an integer in 1..=10000, got 0"),
        "{message}"
    );

    let mut bad_alpha = common::inside_episode(1);
    bad_alpha.filter.as_mut().unwrap().alpha = Some(1.5);
    let message = rejected(&mut client, bad_alpha).await;
    assert!(message.starts_with("filter.alpha:"), "{message}");

    let mut bad_motion = common::inside_episode(1);
    bad_motion.filter.as_mut().unwrap().motion = 7;
    let message = rejected(&mut client, bad_motion).await;
    assert!(
        message.starts_with(
            "filter.motion: expected MOTION_MODEL_PAPER (1) or MOTION_MODEL_SWITCHING (2), got 7"
        ),
        "{message}"
    );

    let mut bad_likelihood = common::inside_episode(1);
    bad_likelihood.filter.as_mut().unwrap().likelihood = 5;
    let message = rejected(&mut client, bad_likelihood).await;
    assert!(
        message.starts_with("filter.likelihood: expected"),
        "{message}"
    );

    let mut bad_switch = common::inside_episode(1);
    bad_switch.filter.as_mut().unwrap().switch_rate = Some(0.8);
    let message = rejected(&mut client, bad_switch).await;
    assert!(message.starts_with("filter.switch_rate:"), "{message}");

    let mut bad_outlier = common::inside_episode(1);
    bad_outlier.filter.as_mut().unwrap().outlier_rate = Some(f64::NAN);
    let message = rejected(&mut client, bad_outlier).await;
    assert!(message.starts_with("filter.outlier_rate:"), "{message}");

    let mut bad_weights = common::inside_episode(1);
    bad_weights.filter.as_mut().unwrap().subgoal_weights = vec![0.5, 0.5];
    let message = rejected(&mut client, bad_weights).await;
    assert!(
        message.starts_with("filter.subgoal_weights: expected one weight per subgoal"),
        "{message}"
    );

    let mut bad_initial = common::inside_episode(1);
    bad_initial.initial_detections[1].r#box = Some(common::bbox(9.0, 9.0, 1.0, 1.0));
    let message = rejected(&mut client, bad_initial).await;
    assert!(
        message.starts_with("initial_detections[1].box: corners must satisfy"),
        "{message}"
    );

    let mut unknown_backend = common::inside_episode(1);
    unknown_backend.vlm_backend = "gpt-9".into();
    let message = rejected(&mut client, unknown_backend).await;
    assert!(
        message.starts_with("vlm_backend: unknown backend \"gpt-9\""),
        "{message}"
    );

    let mut bad_mode = common::inside_episode(1);
    bad_mode.filter.as_mut().unwrap().reward_mode = 9;
    let message = rejected(&mut client, bad_mode).await;
    assert!(message.starts_with("filter.reward_mode:"), "{message}");

    // Nothing was opened by any of these.
    let page = common::scrape(&server).await;
    assert!(
        !page
            .lines()
            .any(|l| l.starts_with("t2reward_episodes_opened_total ")),
        "{page}"
    );
    server.stop().await;
}

#[tokio::test]
async fn filter_settings_out_of_range_cost_no_vlm_query() {
    let vlm = t2reward_fake_vlm::FakeVlm::start().await;
    let server = common::start_with_vlm(&vlm.openai_url(), |_| {}).await;
    let mut client = common::client(&server).await;
    let settings = |alpha| {
        Some(pb::FilterSettings {
            alpha: Some(alpha),
            ..Default::default()
        })
    };
    let message = rejected(
        &mut client,
        pb::OpenEpisodeRequest {
            filter: settings(1.5),
            ..common::place_same_color_episode()
        },
    )
    .await;
    assert_eq!(
        message, "filter.alpha: expected a number in [0, 1], got 1.5",
        "{message}"
    );
    assert_eq!(
        vlm.requests(),
        0,
        "the settings were refused before any VLM stage"
    );

    // The same request with alpha in range is planned by the VLM.
    client
        .open_episode(pb::OpenEpisodeRequest {
            filter: settings(0.5),
            ..common::place_same_color_episode()
        })
        .await
        .unwrap();
    assert!(vlm.requests() > 0);
    server.shutdown().await;
}
