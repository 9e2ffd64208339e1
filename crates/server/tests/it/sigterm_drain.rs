//! SIGTERM to the real binary drains: health turns NOT_SERVING and new episodes are
//! refused while open streams carry on through the grace period; then streams answer
//! the frame they are on and end with UNAVAILABLE, and the process exits 0.

use crate::common;

use std::time::Duration;

use common::served_binary::ServedBinary;

use t2reward_proto::v1::reward_service_client::RewardServiceClient;
use tonic_health::pb::HealthCheckRequest;
use tonic_health::pb::health_check_response::ServingStatus;
use tonic_health::pb::health_client::HealthClient;

#[tokio::test]
async fn sigterm_drains_then_exits_zero() {
    let mut server = ServedBinary::start(
        env!("CARGO_BIN_EXE_t2reward"),
        &[("T2REWARD_SHUTDOWN__GRACE_PERIOD", "1500ms")],
    )
    .await;
    let channel = common::channel(&server).await;
    let mut client = RewardServiceClient::new(channel.clone());
    let id = common::open_inside(&mut client, 9).await;
    let mut stream = common::FrameStream::open(&mut client, &id).await;
    stream.step().await;

    server.sigterm().await;

    // During the grace period: NOT_SERVING, no new episodes, the open stream works.
    let mut health = HealthClient::new(channel.clone());
    let mut status = ServingStatus::Serving;
    for _ in 0..50 {
        status = health
            .check(HealthCheckRequest {
                service: String::new(),
            })
            .await
            .unwrap()
            .into_inner()
            .status();
        if status == ServingStatus::NotServing {
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    assert_eq!(status, ServingStatus::NotServing);
    let refused = client
        .open_episode(common::inside_episode(10))
        .await
        .unwrap_err();
    assert_eq!(refused.code(), tonic::Code::Unavailable);
    assert!(
        refused.message().contains("shutting down"),
        "{}",
        refused.message()
    );
    // The stream carries on during the grace period: frame 1 is answered.
    stream.step().await;

    // After it: the stream ends with UNAVAILABLE and the process exits 0.
    let end = tokio::time::timeout(Duration::from_secs(10), stream.end())
        .await
        .unwrap();
    assert_eq!(end.code(), tonic::Code::Unavailable);
    drop(stream);
    let exit = tokio::time::timeout(Duration::from_secs(20), server.child.wait())
        .await
        .unwrap()
        .unwrap();
    assert!(exit.success(), "{exit:?}");
}
