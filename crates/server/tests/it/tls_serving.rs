//! With a certificate configured the gRPC port speaks TLS only: a client trusting the
//! certificate gets through, a plaintext client does not.

use crate::common;
use crate::common::served_binary;

const BINARY: &str = env!("CARGO_BIN_EXE_t2reward");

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

#[tokio::test]
async fn health_speaks_mutual_tls_and_says_why_it_cannot_connect() {
    let dir = std::env::temp_dir().join(format!("t2reward-mtls-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let write = |name: &str, pem: String| {
        let path = dir.join(name);
        std::fs::write(&path, pem).unwrap();
        path.display().to_string()
    };
    let server_cert = rcgen::generate_simple_self_signed(vec!["localhost".to_owned()]).unwrap();
    let client_cert = rcgen::generate_simple_self_signed(vec!["actor".to_owned()]).unwrap();
    let (cert, key) = (
        write("cert.pem", server_cert.cert.pem()),
        write("key.pem", server_cert.signing_key.serialize_pem()),
    );
    let (client, client_key) = (
        write("client.pem", client_cert.cert.pem()),
        write("client-key.pem", client_cert.signing_key.serialize_pem()),
    );
    let server = common::start_with(|c| {
        c.tls.cert = Some(cert.clone().into());
        c.tls.key = Some(key.clone().into());
        // The client's self-signed certificate is its own CA.
        c.tls.client_ca = Some(client.clone().into());
    })
    .await;
    let addr = format!("localhost:{}", server.grpc_addr().port());
    let tls = [
        "--addr",
        &addr,
        "--tls-ca",
        &cert,
        "--tls-domain",
        "localhost",
    ];
    let output = health(&tls, &["--tls-cert", &client, "--tls-key", &client_key]).await;
    assert!(output.status.success(), "{output:?}");
    assert_eq!(String::from_utf8_lossy(&output.stdout).trim(), "SERVING");

    // Without a client certificate the server refuses the handshake.
    let output = health(&tls, &[]).await;
    assert!(!output.status.success(), "{output:?}");

    // Nothing listening: the message says so instead of "transport error".
    let args = ["health", "--addr", "127.0.0.1:1", "--timeout", "5s"];
    let output = served_binary::run_to_exit(BINARY, &args, &[]).await;
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success(), "{output:?}");
    assert!(stderr.contains("refused"), "{stderr}");
    server.shutdown().await;
    std::fs::remove_dir_all(dir).unwrap();
}

/// `t2reward health` with `args` then `extra`, run to its exit.
async fn health(args: &[&str], extra: &[&str]) -> std::process::Output {
    let args: Vec<&str> = ["health"]
        .iter()
        .chain(args)
        .chain(extra)
        .copied()
        .collect();
    served_binary::run_to_exit(BINARY, &args, &[]).await
}
