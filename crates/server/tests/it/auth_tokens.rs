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
struct Token(MetadataValue<tonic::metadata::Ascii>);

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

fn with_token(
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
    assert_eq!(status.code(), Code::Unauthenticated);
    assert!(
        status.message().contains("authorization: Bearer"),
        "{}",
        status.message()
    );

    let mut wrong = with_token(channel.clone(), "actor-c");
    let status = wrong
        .open_episode(common::inside_episode(1))
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::Unauthenticated);
    assert_eq!(status.message(), "invalid bearer token");

    let mut a = with_token(channel.clone(), "actor-a");
    let mut b = with_token(channel.clone(), "actor-b");
    let id = a
        .open_episode(common::inside_episode(1))
        .await
        .unwrap()
        .into_inner()
        .episode_id;
    let frames = vec![common::moving_frame(4)];
    a.push_frames(pb::PushFramesRequest {
        episode_id: id.clone(),
        frames: frames.clone(),
    })
    .await
    .unwrap();

    // Another token sees nothing: the same answer as for an id that never existed.
    let status = b
        .get_episode(pb::GetEpisodeRequest {
            episode_id: id.clone(),
            include_trace: false,
        })
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::NotFound);
    assert_eq!(status.message(), format!("episode {id} not found"));
    let status = b
        .push_frames(pb::PushFramesRequest {
            episode_id: id.clone(),
            frames,
        })
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::NotFound);
    let status = b
        .close_episode(pb::CloseEpisodeRequest {
            episode_id: id.clone(),
        })
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::NotFound);
    let request = pb::StreamFramesRequest {
        episode_id: id.clone(),
        frame: Some(common::moving_frame(5)),
    };
    let status = b
        .stream_frames(tokio_stream::iter(vec![request]))
        .await
        .unwrap()
        .into_inner()
        .message()
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::NotFound);

    // The owner still has it, untouched by the other's attempts.
    let state = a
        .get_episode(pb::GetEpisodeRequest {
            episode_id: id.clone(),
            include_trace: false,
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(state.counters.unwrap().frames, 1);
    a.close_episode(pb::CloseEpisodeRequest { episode_id: id })
        .await
        .unwrap();

    // Health needs no token.
    let mut health = tonic_health::pb::health_client::HealthClient::new(channel);
    health
        .check(tonic_health::pb::HealthCheckRequest {
            service: String::new(),
        })
        .await
        .unwrap();

    let page = common::scrape(&server).await;
    assert!(
        page.contains(r#"t2reward_auth_failures_total{reason="missing"} 1"#),
        "{page}"
    );
    assert!(
        page.contains(r#"t2reward_auth_failures_total{reason="invalid"} 1"#),
        "{page}"
    );
    // Refused calls are accounted like any other, with their code.
    assert!(
        page.contains(
            r#"t2reward_rpc_duration_seconds_count{method="OpenEpisode",code="UNAUTHENTICATED"} 2"#
        ),
        "{page}"
    );
    server.shutdown().await;
}
