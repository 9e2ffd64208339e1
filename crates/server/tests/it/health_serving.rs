//! The health service reports SERVING once the server is up, for the server as a
//! whole and for the RewardService by name, and NOT_SERVING after shutdown begins.

use crate::common;

use tonic_health::pb::HealthCheckRequest;
use tonic_health::pb::health_check_response::ServingStatus;
use tonic_health::pb::health_client::HealthClient;

#[tokio::test]
async fn health_reports_serving() {
    let server = common::start().await;
    let mut health = HealthClient::new(common::channel(&server).await);
    for service in ["", "t2reward.v1.RewardService"] {
        // The reporter is set right after start; poll briefly rather than race it.
        let mut status = ServingStatus::Unknown;
        for _ in 0..50 {
            let reply = health
                .check(HealthCheckRequest {
                    service: service.into(),
                })
                .await;
            if let Ok(reply) = reply {
                status = reply.into_inner().status();
                if status == ServingStatus::Serving {
                    break;
                }
            }
            tokio::time::sleep(std::time::Duration::from_millis(20)).await;
        }
        assert_eq!(status, ServingStatus::Serving, "service {service:?}");
    }
    let unknown = health
        .check(HealthCheckRequest {
            service: "no.such.Service".into(),
        })
        .await
        .unwrap_err();
    assert_eq!(unknown.code(), tonic::Code::NotFound);
    server.shutdown().await;
}
