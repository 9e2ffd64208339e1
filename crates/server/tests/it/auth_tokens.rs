//! With tokens configured: no token and a wrong token are UNAUTHENTICATED, an episode
//! answers only the token that opened it (NOT_FOUND for any other), and health stays
//! open for probes.

use crate::common;

use t2reward_proto::v1 as pb;
use t2reward_proto::v1::reward_service_client::RewardServiceClient;
use tonic::Code;
use tonic::metadata::MetadataValue;
use tonic::service::interceptor::InterceptedService;
use tonic::transport::Channel;

/// Adds `authorization: Bearer <token>` to every call, as an actor would.
#[derive(Clone)]
pub(crate) struct Token(MetadataValue<tonic::metadata::Ascii>);

impl tonic::service::Interceptor for Token {
    fn call(
        &mut self,
        mut request: tonic::Request<()>,
    ) -> Result<tonic::Request<()>, tonic::Status> {
        request
            .metadata_mut()
            .insert("authorization", self.0.clone());
        Ok(request)
    }
}

pub(crate) fn with_token(
    channel: Channel,
    token: &str,
) -> RewardServiceClient<InterceptedService<Channel, Token>> {
    RewardServiceClient::with_interceptor(
        channel,
        Token(format!("Bearer {token}").parse().unwrap()),
    )
}

#[tokio::test]
async fn tokens_guard_the_api_and_bind_episodes_to_their_opener() {
    let server =
        common::start_with(|c| c.auth.tokens = vec!["actor-a".into(), "actor-b".into()]).await;
    let channel = common::channel(&server).await;

    let mut anonymous = RewardServiceClient::new(channel.clone());
    let status = anonymous
        .open_episode(common::inside_episode(1))
        .await
        .unwrap_err();
    common::assert_status(&status, Code::Unauthenticated, "authorization: Bearer");

    let mut wrong = with_token(channel.clone(), "actor-c");
    let status = wrong.open_episode(common::inside_episode(1)).await;
    let status = status.unwrap_err();
    assert_eq!(status.code(), Code::Unauthenticated);
    assert_eq!(status.message(), "invalid bearer token");

    let mut a = with_token(channel.clone(), "actor-a");
    let mut b = with_token(channel, "actor-b");
    let opened = a.open_episode(common::inside_episode(1)).await;
    let id = opened.unwrap().into_inner().episode_id;
    let frames = vec![common::moving_frame(4)];
    a.push_frames(common::push_request(&id, frames.clone()))
        .await
        .unwrap();

    // Another token sees nothing: the same answer as for an id that never existed.
    let status = b.get_episode(common::get_request(&id)).await.unwrap_err();
    assert_eq!(status.code(), Code::NotFound);
    assert_eq!(status.message(), format!("episode {id} not found"));
    let status = b.push_frames(common::push_request(&id, frames)).await;
    assert_eq!(status.unwrap_err().code(), Code::NotFound);
    let status = b.close_episode(common::close_request(&id)).await;
    assert_eq!(status.unwrap_err().code(), Code::NotFound);
    let request = pb::StreamFramesRequest {
        episode_id: id.clone(),
        frame: Some(common::moving_frame(5)),
    };
    let call = b.stream_frames(tokio_stream::iter(vec![request])).await;
    assert_eq!(common::stream_error(call).await.code(), Code::NotFound);

    // The owner still has it, untouched by the other's attempts.
    let state = a.get_episode(common::get_request(&id)).await.unwrap();
    assert_eq!(state.into_inner().counters.unwrap().frames, 1);
    a.close_episode(common::close_request(&id)).await.unwrap();

    // Health needs no token.
    common::health(&server).await;

    let page = common::scrape(&server).await;
    for series in [
        r#"t2reward_auth_failures_total{reason="missing"} 1"#,
        r#"t2reward_auth_failures_total{reason="invalid"} 1"#,
        // Refused calls are accounted like any other, with their code.
        r#"t2reward_rpc_duration_seconds_count{method="OpenEpisode",code="UNAUTHENTICATED"} 2"#,
    ] {
        assert!(page.contains(series), "{series} not in\n{page}");
    }
    server.shutdown().await;
}
