//! Calls naming an episode that does not exist get NOT_FOUND with the id in the
//! message; a malformed id gets INVALID_ARGUMENT saying what an id looks like.

use crate::common;

use t2reward_proto::v1 as pb;
use tonic::Code;

const UNKNOWN: &str = "0123456789abcdef0123456789abcdef";

#[tokio::test]
async fn unknown_episode_is_not_found() {
    let server = common::start().await;
    let mut client = common::client(&server).await;

    let get = client
        .get_episode(pb::GetEpisodeRequest {
            episode_id: UNKNOWN.into(),
            include_trace: false,
        })
        .await
        .unwrap_err();
    assert_eq!(get.code(), Code::NotFound);
    assert_eq!(get.message(), format!("episode {UNKNOWN} not found"));
    assert_eq!(
        get.metadata().get("t2reward-error").unwrap(),
        "episode_not_found"
    );

    let close = client
        .close_episode(pb::CloseEpisodeRequest {
            episode_id: UNKNOWN.into(),
        })
        .await
        .unwrap_err();
    assert_eq!(close.code(), Code::NotFound);

    let push = client
        .push_frames(pb::PushFramesRequest {
            episode_id: UNKNOWN.into(),
            frames: vec![pb::Frame::default()],
        })
        .await
        .unwrap_err();
    assert_eq!(push.code(), Code::NotFound);

    let request = pb::StreamFramesRequest {
        episode_id: UNKNOWN.into(),
        frame: Some(pb::Frame::default()),
    };
    let mut stream = client
        .stream_frames(tokio_stream::iter(vec![request]))
        .await
        .unwrap()
        .into_inner();
    let streamed = stream.message().await.unwrap_err();
    assert_eq!(streamed.code(), Code::NotFound);

    let malformed = client
        .get_episode(pb::GetEpisodeRequest {
            episode_id: "nope".into(),
            include_trace: false,
        })
        .await
        .unwrap_err();
    assert_eq!(malformed.code(), Code::InvalidArgument);
    assert!(
        malformed.message().contains("32 hex digits"),
        "{}",
        malformed.message()
    );
    server.shutdown().await;
}
