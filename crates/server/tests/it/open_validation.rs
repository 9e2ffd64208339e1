//! OpenEpisode rejects what it cannot track with INVALID_ARGUMENT naming the field.

use crate::common;
use crate::common::Served as _;
use crate::common::served_binary::ServedBinary;

use t2reward_proto::v1 as pb;
use t2reward_proto::v1::reward_service_client::RewardServiceClient;
use tonic::Code;
use tonic::transport::Channel;

async fn rejected(
    client: &mut RewardServiceClient<Channel>,
    request: pb::OpenEpisodeRequest,
) -> String {
    let status = client.open_episode(request).await.unwrap_err();
    assert_eq!(status.code(), Code::InvalidArgument, "{}", status.message());
    status.message().to_owned()
}

/// [`common::inside_episode`] with `adjust` applied to its filter settings.
fn with_filter(adjust: fn(&mut pb::FilterSettings)) -> pb::OpenEpisodeRequest {
    let mut request = common::inside_episode(1);
    adjust(request.filter.as_mut().unwrap());
    request
}

#[tokio::test]
async fn bad_open_requests_name_their_field() {
    // The real binary in its own process, whose metrics count this test's calls only.
    let server = ServedBinary::start(env!("CARGO_BIN_EXE_t2reward"), &[]).await;
    let mut client = common::client(&server).await;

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

    let mut bad_initial = common::inside_episode(1);
    bad_initial.initial_detections[1].r#box = Some(common::bbox(9.0, 9.0, 1.0, 1.0));
    let cases: Vec<(pb::OpenEpisodeRequest, &str)> = vec![
        (
            pb::OpenEpisodeRequest {
                task: "  ".into(),
                ..common::inside_episode(1)
            },
            "task: must not be empty",
        ),
        (
            pb::OpenEpisodeRequest {
                image_size: None,
                ..common::inside_episode(1)
            },
            "image: send the first frame",
        ),
        (
            pb::OpenEpisodeRequest {
                image: b"not an image".to_vec(),
                ..common::inside_episode(1)
            },
            "image:",
        ),
        (
            with_filter(|f| f.particles = Some(0)),
            "filter.particles: expected an integer in 1..=10000, got 0",
        ),
        (with_filter(|f| f.alpha = Some(1.5)), "filter.alpha:"),
        (
            with_filter(|f| f.motion = 7),
            "filter.motion: expected MOTION_MODEL_PAPER (1) or MOTION_MODEL_SWITCHING (2), got 7",
        ),
        (
            with_filter(|f| f.likelihood = 5),
            "filter.likelihood: expected",
        ),
        (
            with_filter(|f| f.switch_rate = Some(0.8)),
            "filter.switch_rate:",
        ),
        (
            with_filter(|f| f.outlier_rate = Some(f64::NAN)),
            "filter.outlier_rate:",
        ),
        (
            with_filter(|f| f.subgoal_weights = vec![0.5, 0.5]),
            "filter.subgoal_weights: expected one weight per subgoal",
        ),
        (
            bad_initial,
            "initial_detections[1].box: corners must satisfy",
        ),
        (
            pb::OpenEpisodeRequest {
                vlm_backend: "gpt-9".into(),
                ..common::inside_episode(1)
            },
            "vlm_backend: unknown backend \"gpt-9\"",
        ),
        (with_filter(|f| f.reward_mode = 9), "filter.reward_mode:"),
    ];
    for (request, prefix) in cases {
        let message = rejected(&mut client, request).await;
        assert!(
            message.starts_with(prefix),
            "expected {prefix:?}, got {message:?}"
        );
    }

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
