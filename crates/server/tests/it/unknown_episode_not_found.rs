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

    let get = client.get_episode(common::get_request(UNKNOWN)).await;
    let get = get.unwrap_err();
    assert_eq!(get.code(), Code::NotFound);
    assert_eq!(get.message(), format!("episode {UNKNOWN} not found"));
    assert_eq!(common::error_kind(&get), Some("episode_not_found"));

    let close = client.close_episode(common::close_request(UNKNOWN)).await;
    assert_eq!(close.unwrap_err().code(), Code::NotFound);

    let push = client
        .push_frames(common::push_request(UNKNOWN, vec![pb::Frame::default()]))
        .await;
    assert_eq!(push.unwrap_err().code(), Code::NotFound);

    let request = pb::StreamFramesRequest {
        episode_id: UNKNOWN.into(),
        frame: Some(pb::Frame::default()),
    };
    let call = client
        .stream_frames(tokio_stream::iter(vec![request]))
        .await;
    assert_eq!(common::stream_error(call).await.code(), Code::NotFound);

    let malformed = client.get_episode(common::get_request("nope")).await;
    common::assert_status(
        &malformed.unwrap_err(),
        Code::InvalidArgument,
        "32 hex digits",
    );
    server.shutdown().await;
}
