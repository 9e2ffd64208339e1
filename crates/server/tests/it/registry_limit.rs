//! The registry's limit: beyond `episodes.max_open` open episodes, OpenEpisode gets
//! RESOURCE_EXHAUSTED saying what the limit is; closing one frees a place.

use crate::common;

use tonic::Code;

#[tokio::test]
async fn opening_beyond_the_limit_is_resource_exhausted() {
    let server = common::start_with(|c| c.episodes.max_open = 2).await;
    let mut client = common::client(&server).await;
    let first = common::open_inside(&mut client, 1).await;
    common::open_inside(&mut client, 2).await;

    let refused = client.open_episode(common::inside_episode(3)).await;
    let refused = refused.unwrap_err();
    common::assert_status(&refused, Code::ResourceExhausted, "the limit is 2");
    assert_eq!(common::error_kind(&refused), Some("too_many_episodes"));

    client
        .close_episode(common::close_request(&first))
        .await
        .unwrap();
    common::open_inside(&mut client, 4).await;

    // The closed episode now answers NOT_FOUND saying it was closed.
    let gone = client.get_episode(common::get_request(&first)).await;
    common::assert_status(&gone.unwrap_err(), Code::NotFound, "it was closed");
    server.shutdown().await;
}
