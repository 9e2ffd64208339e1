//! The registry's limit: beyond `episodes.max_open` open episodes, OpenEpisode gets
//! RESOURCE_EXHAUSTED saying what the limit is; closing one frees a place.

use crate::common;

use t2reward_proto::v1 as pb;
use tonic::Code;

#[tokio::test]
async fn opening_beyond_the_limit_is_resource_exhausted() {
    let server = common::start_with(|c| c.episodes.max_open = 2).await;
    let mut client = common::client(&server).await;
    let first = client
        .open_episode(common::inside_episode(1))
        .await
        .unwrap()
        .into_inner();
    client
        .open_episode(common::inside_episode(2))
        .await
        .unwrap();

    let refused = client
        .open_episode(common::inside_episode(3))
        .await
        .unwrap_err();
    assert_eq!(refused.code(), Code::ResourceExhausted);
    assert!(
        refused.message().contains("the limit is 2"),
        "{}",
        refused.message()
    );
    assert_eq!(
        refused.metadata().get("t2reward-error").unwrap(),
        "too_many_episodes"
    );

    client
        .close_episode(pb::CloseEpisodeRequest {
            episode_id: first.episode_id.clone(),
        })
        .await
        .unwrap();
    client
        .open_episode(common::inside_episode(4))
        .await
        .unwrap();

    // The closed episode now answers NOT_FOUND saying it was closed.
    let gone = client
        .get_episode(pb::GetEpisodeRequest {
            episode_id: first.episode_id,
            include_trace: false,
        })
        .await
        .unwrap_err();
    assert_eq!(gone.code(), Code::NotFound);
    assert!(
        gone.message().contains("it was closed"),
        "{}",
        gone.message()
    );
    server.shutdown().await;
}
