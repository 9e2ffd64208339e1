//! With a certificate configured the gRPC port speaks TLS only: a client trusting the
//! certificate gets through, a plaintext client does not.

use crate::common;

use t2reward_proto::v1::reward_service_client::RewardServiceClient;
use tonic::transport::{Certificate, ClientTlsConfig, Endpoint};

#[tokio::test]
async fn the_api_is_served_over_tls() {
    let cert = rcgen::generate_simple_self_signed(vec!["localhost".to_owned()]).unwrap();
    let dir = std::env::temp_dir().join(format!("t2reward-tls-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (cert_path, key_path) = (dir.join("cert.pem"), dir.join("key.pem"));
    std::fs::write(&cert_path, cert.cert.pem()).unwrap();
    std::fs::write(&key_path, cert.signing_key.serialize_pem()).unwrap();

    let server = common::start_with(|c| {
        c.tls.cert = Some(cert_path.clone());
        c.tls.key = Some(key_path.clone());
    })
    .await;
    let port = server.grpc_addr().port();

    let tls = ClientTlsConfig::new()
        .ca_certificate(Certificate::from_pem(cert.cert.pem()))
        .domain_name("localhost");
    let channel = Endpoint::from_shared(format!("https://localhost:{port}"))
        .unwrap()
        .tls_config(tls)
        .unwrap()
        .connect()
        .await
        .unwrap();
    let mut client = RewardServiceClient::new(channel);
    let id = common::open_inside(&mut client, 1).await;
    assert_eq!(id.len(), 32);

    let plain = Endpoint::from_shared(format!("http://127.0.0.1:{port}"))
        .unwrap()
        .connect()
        .await;
    if let Ok(channel) = plain {
        let refused = RewardServiceClient::new(channel)
            .open_episode(common::inside_episode(2))
            .await;
        assert!(refused.is_err(), "a plaintext call must not be served");
    }
    server.shutdown().await;
    std::fs::remove_dir_all(dir).unwrap();
}
