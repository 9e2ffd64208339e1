//! A client that probes or misuses the service, against the real binary configured as
//! it is deployed (through `T2REWARD_*` variables): each test reproduces one way a
//! client could learn, bloat or bypass something, and asserts that it no longer can.

use std::process::Stdio;
use std::time::Duration;

use t2reward_proto::v1 as pb;
use t2reward_proto::v1::reward_service_client::RewardServiceClient;
use tonic::Code;

use crate::auth_tokens::with_token;
use crate::common;
use crate::common::Served as _;
use crate::common::served_binary::ServedBinary;

const BINARY: &str = env!("CARGO_BIN_EXE_t2reward");

/// The longest status message a client should ever see for one bad value.
const SHORT_MESSAGE: usize = 512;

#[tokio::test]
async fn tokens_from_the_environment_guard_the_api() {
    let server = ServedBinary::start(BINARY, &[("T2REWARD_AUTH__TOKENS", r#"["actor-a"]"#)]).await;
    let channel = common::channel(&server).await;
    let status = RewardServiceClient::new(channel.clone())
        .open_episode(common::inside_episode(1))
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::Unauthenticated, "{status:?}");
    with_token(channel, "actor-a")
        .open_episode(common::inside_episode(1))
        .await
        .unwrap();
    server.stop().await;
}

#[tokio::test]
async fn tls_files_that_are_not_there_stop_the_start() {
    let stderr = serve_fails(&[
        ("T2REWARD_TLS__CERT", "/nonexistent/t2reward-cert.pem"),
        ("T2REWARD_TLS__KEY", "/nonexistent/t2reward-key.pem"),
    ])
    .await;
    assert!(
        stderr.contains("/nonexistent/t2reward-cert.pem"),
        "the error names the file: {stderr}"
    );
}

#[tokio::test]
async fn a_foreign_token_learns_nothing_of_a_closed_episode() {
    let server = ServedBinary::start(
        BINARY,
        &[("T2REWARD_AUTH__TOKENS", r#"["actor-a", "actor-b"]"#)],
    )
    .await;
    let channel = common::channel(&server).await;
    let mut a = with_token(channel.clone(), "actor-a");
    let mut b = with_token(channel, "actor-b");
    let id = a
        .open_episode(common::inside_episode(2))
        .await
        .unwrap()
        .into_inner()
        .episode_id;
    a.close_episode(pb::CloseEpisodeRequest {
        episode_id: id.clone(),
    })
    .await
    .unwrap();
    let get = |episode_id: String| pb::GetEpisodeRequest {
        episode_id,
        include_trace: false,
    };

    let owner = a.get_episode(get(id.clone())).await.unwrap_err();
    assert_eq!(owner.code(), Code::NotFound);
    assert!(owner.message().contains("closed"), "{}", owner.message());

    // Another token gets exactly what an id nobody ever opened gets.
    let unknown_id = "0123456789abcdef0123456789abcdef";
    let foreign = b.get_episode(get(id.clone())).await.unwrap_err();
    let unknown = b.get_episode(get(unknown_id.into())).await.unwrap_err();
    assert_eq!(foreign.code(), Code::NotFound);
    assert_eq!(
        foreign.message().replace(&id, "ID"),
        unknown.message().replace(unknown_id, "ID")
    );
    assert_eq!(
        foreign.metadata().get("t2reward-error"),
        unknown.metadata().get("t2reward-error"),
        "the same kind"
    );
    server.stop().await;
}

#[tokio::test]
async fn huge_values_are_not_echoed_whole() {
    let server = ServedBinary::start(BINARY, &[]).await;
    let mut client = common::client(&server).await;
    let huge = "x".repeat(1 << 20);

    let status = client
        .get_episode(pb::GetEpisodeRequest {
            episode_id: huge.clone(),
            include_trace: false,
        })
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::InvalidArgument, "{status:?}");
    assert!(
        status.message().contains("episode_id"),
        "{}",
        status.message()
    );
    assert!(
        status.message().len() < SHORT_MESSAGE,
        "{}",
        status.message().len()
    );

    let mut request = common::inside_episode(3);
    request.labels.insert(huge, "v".into());
    let status = client.open_episode(request).await.unwrap_err();
    assert_eq!(status.code(), Code::InvalidArgument, "{status:?}");
    assert!(
        status.message().starts_with("labels[\"xxx"),
        "{}",
        &status.message()[..80]
    );
    assert!(
        status.message().len() < SHORT_MESSAGE,
        "{}",
        status.message().len()
    );

    let mut request = common::inside_episode(4);
    request.vlm_backend = "y".repeat(1 << 20);
    let status = client.open_episode(request).await.unwrap_err();
    assert_eq!(status.code(), Code::InvalidArgument, "{status:?}");
    assert!(
        status.message().len() < SHORT_MESSAGE,
        "{}",
        status.message().len()
    );
    assert!(
        status.message().ends_with("this server has \"rules\""),
        "each backend is named once: {}",
        status.message()
    );
    server.stop().await;
}

#[tokio::test]
async fn an_undecodable_image_says_image_once() {
    let server = ServedBinary::start(BINARY, &[]).await;
    let mut client = common::client(&server).await;
    let mut request = common::inside_episode(5);
    request.image = b"not an image at all".to_vec();
    let status = client.open_episode(request).await.unwrap_err();
    assert_eq!(status.code(), Code::InvalidArgument, "{status:?}");
    assert!(
        status.message().starts_with("image: "),
        "{}",
        status.message()
    );
    assert!(
        !status.message().contains("image: image:"),
        "{}",
        status.message()
    );
    server.stop().await;
}

#[tokio::test]
async fn absurd_sizes_and_weights_are_refused() {
    let server = ServedBinary::start(BINARY, &[]).await;
    let mut client = common::client(&server).await;

    // No image, only a declared size: it is held to the pixel limit all the same.
    let mut request = common::inside_episode(6);
    request.image_size = Some(pb::ImageSize {
        width: u32::MAX,
        height: u32::MAX,
    });
    let status = client.open_episode(request).await.unwrap_err();
    assert_eq!(status.code(), Code::InvalidArgument, "{status:?}");
    assert!(
        status
            .message()
            .starts_with("image_size: is 4294967295x4294967295"),
        "{}",
        status.message()
    );

    // Weights this large would make every reward infinite.
    let mut request = common::inside_episode(7);
    request.filter.as_mut().unwrap().subgoal_weights = vec![1.7e308];
    let status = client.open_episode(request).await.unwrap_err();
    assert_eq!(status.code(), Code::InvalidArgument, "{status:?}");
    assert!(
        status
            .message()
            .starts_with("filter.subgoal_weights: expected weights in [0, 1e6]"),
        "{}",
        status.message()
    );

    let mut request = common::inside_episode(8);
    request.filter.as_mut().unwrap().trace_length = Some(100_000);
    let status = client.open_episode(request).await.unwrap_err();
    assert_eq!(status.code(), Code::InvalidArgument, "{status:?}");
    assert!(
        status
            .message()
            .starts_with("filter.trace_length: expected at most 10000 rows"),
        "{}",
        status.message()
    );

    let huge = "z".repeat(1 << 20);
    type Set = fn(&mut pb::SubgoalSpec, String);
    let cases: [(&str, Set); 2] = [
        ("plan.subgoals[0].text", |s, v| s.text = v),
        ("plan.subgoals[0].references[0]", |s, v| {
            s.references = vec![v]
        }),
    ];
    for (field, set) in cases {
        let mut request = common::inside_episode(9);
        set(
            &mut request.plan.as_mut().unwrap().subgoals[0],
            huge.clone(),
        );
        let status = client.open_episode(request).await.unwrap_err();
        assert_eq!(status.code(), Code::InvalidArgument, "{status:?}");
        assert!(
            status
                .message()
                .starts_with(&format!("{field}: is 1048576 bytes long")),
            "{}",
            status.message()
        );
    }
    server.stop().await;
}

/// `t2reward serve` with `env` added; its exit status and stderr, once it has exited.
async fn serve_fails(env: &[(&str, &str)]) -> String {
    let output = tokio::process::Command::new(BINARY)
        .args([
            "serve",
            "--grpc-addr",
            "127.0.0.1:0",
            "--metrics-addr",
            "127.0.0.1:0",
        ])
        .envs(env.iter().copied())
        .stdin(Stdio::null())
        .kill_on_drop(true)
        .output();
    let output = tokio::time::timeout(Duration::from_secs(30), output)
        .await
        .expect("a server with settings it cannot apply must not start")
        .unwrap();
    assert!(!output.status.success(), "{output:?}");
    String::from_utf8_lossy(&output.stderr).into_owned()
}

#[tokio::test]
async fn settings_that_would_spin_or_outlast_the_drain_stop_the_start() {
    let stderr = serve_fails(&[("T2REWARD_EPISODES__SWEEP_INTERVAL", "1ns")]).await;
    assert!(
        stderr.contains("episodes.sweep_interval: must be at least 100ms, got 1ns"),
        "{stderr}"
    );
    let stderr = serve_fails(&[
        ("T2REWARD_SHUTDOWN__GRACE_PERIOD", "30s"),
        ("T2REWARD_SHUTDOWN__DRAIN_TIMEOUT", "6s"),
    ])
    .await;
    assert!(
        stderr.contains("shutdown.grace_period: must not be longer than shutdown.drain_timeout"),
        "{stderr}"
    );
}

#[tokio::test]
async fn affordance_check_reads_no_further_than_a_program_may_be() {
    let output = tokio::process::Command::new(BINARY)
        .args(["affordance", "check", "/dev/zero", "--labels", "red cube"])
        .kill_on_drop(true)
        .output();
    let output = tokio::time::timeout(Duration::from_secs(30), output)
        .await
        .expect("reading /dev/zero whole never ends")
        .unwrap();
    assert!(!output.status.success(), "{output:?}");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("longer than 16384 bytes"), "{stderr}");
}

#[tokio::test]
async fn a_task_cannot_forge_text_log_lines() {
    use tokio::io::{AsyncBufReadExt, BufReader};
    let mut child = tokio::process::Command::new(BINARY)
        .args([
            "serve",
            "--grpc-addr",
            "127.0.0.1:0",
            "--metrics-addr",
            "127.0.0.1:0",
        ])
        .args(["--log-format", "text"])
        .env("NO_COLOR", "1")
        .stderr(Stdio::piped())
        .kill_on_drop(true)
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    let grpc_addr = loop {
        let line = lines.next_line().await.unwrap().expect("the server exited");
        if let Some(rest) = line.split("grpc_addr=").nth(1) {
            break rest.split_whitespace().next().unwrap().to_owned();
        }
    };
    let channel = tonic::transport::Endpoint::from_shared(format!("http://{grpc_addr}"))
        .unwrap()
        .connect()
        .await
        .unwrap();
    let mut request = common::inside_episode(8);
    request.task = "Put the red cube in the red bowl\nERROR forged line \u{1b}[31mred".into();
    RewardServiceClient::new(channel)
        .open_episode(request)
        .await
        .unwrap();
    let opened = loop {
        let line = lines.next_line().await.unwrap().expect("the server exited");
        assert!(!line.starts_with("ERROR forged"), "a forged line: {line}");
        if line.contains("episode opened") {
            break line;
        }
    };
    assert!(opened.contains(r"red bowl\nERROR forged"), "{opened}");
    assert!(!opened.contains('\u{1b}'), "a raw escape: {opened:?}");
}

#[tokio::test]
async fn recheck_is_held_to_open_episodes_limits() {
    let server = ServedBinary::start(BINARY, &[]).await;
    let mut client = common::client(&server).await;
    let id = client
        .open_episode(common::inside_episode(9))
        .await
        .unwrap()
        .into_inner()
        .episode_id;
    let recheck = |detections: Vec<pb::Detection>| pb::RecheckRequest {
        episode_id: id.clone(),
        image: common::png(640, 480),
        detections,
    };
    let cube = |label: String| common::detection(&label, common::bbox(10.0, 10.0, 20.0, 20.0));

    let many: Vec<pb::Detection> = (0..65_536)
        .map(|i| cube(format!("cube {}", i % 8)))
        .collect();
    let status = client.recheck(recheck(many)).await.unwrap_err();
    assert_eq!(status.code(), Code::InvalidArgument, "{status:?}");
    assert!(
        status
            .message()
            .starts_with("detections: has 65536 entries, at most 256"),
        "{}",
        status.message()
    );

    let distinct: Vec<pb::Detection> = (0..100).map(|i| cube(format!("object {i}"))).collect();
    let status = client.recheck(recheck(distinct)).await.unwrap_err();
    assert_eq!(status.code(), Code::InvalidArgument, "{status:?}");
    assert!(
        status
            .message()
            .contains("100 distinct labels, more than the 64 objects"),
        "{}",
        status.message()
    );

    // The episode is untouched and still answers.
    let state = common::episode_state(&mut client, &id).await;
    assert_eq!(state.plan.unwrap().objects.len(), 2);
    server.stop().await;
}

#[tokio::test]
async fn a_stream_ends_with_its_episode() {
    let server = ServedBinary::start(
        BINARY,
        &[
            ("T2REWARD_EPISODES__MAX_OPEN", "2"),
            ("T2REWARD_EPISODES__IDLE_TIMEOUT", "2s"),
            ("T2REWARD_EPISODES__SWEEP_INTERVAL", "100ms"),
        ],
    )
    .await;
    let mut client = common::client(&server).await;
    let kind = |status: &tonic::Status| {
        let value = status.metadata().get("t2reward-error").unwrap();
        value.to_str().unwrap().to_owned()
    };
    let wait = Duration::from_secs(20);
    // Twice as many as the server holds: a closed episode's stream does not keep it.
    let mut ended = Vec::new();
    for seed in 0..4 {
        let id = client
            .open_episode(common::inside_episode(seed))
            .await
            .unwrap()
            .into_inner()
            .episode_id;
        let mut stream = common::FrameStream::open(&mut client, &id).await;
        stream.step().await;
        client
            .close_episode(pb::CloseEpisodeRequest { episode_id: id })
            .await
            .unwrap();
        let status = tokio::time::timeout(wait, stream.end())
            .await
            .expect("the stream ends with its episode, without another frame");
        assert_eq!(status.code(), Code::NotFound, "{status:?}");
        assert_eq!(kind(&status), "episode_closed");
        ended.push(stream);
    }
    let id = client
        .open_episode(common::inside_episode(9))
        .await
        .unwrap()
        .into_inner()
        .episode_id;
    let mut idle = common::FrameStream::open(&mut client, &id).await;
    idle.step().await;
    let status = tokio::time::timeout(wait, idle.end())
        .await
        .expect("an idle stream ends when its episode expires");
    assert_eq!(status.code(), Code::NotFound, "{status:?}");
    assert_eq!(kind(&status), "episode_expired");
    let scrape = common::scrape(&server).await;
    assert!(
        scrape.lines().any(|l| l == "t2reward_episodes_active 0"),
        "{scrape}"
    );
    server.stop().await;
}

/// Sends and receives message bytes as they are, to put on the wire what no generated
/// client would.
#[derive(Debug, Clone, Copy, Default)]
struct RawCodec;

impl tonic::codec::Codec for RawCodec {
    type Encode = Vec<u8>;
    type Decode = Vec<u8>;
    type Encoder = RawCodec;
    type Decoder = RawCodec;

    fn encoder(&mut self) -> Self::Encoder {
        RawCodec
    }

    fn decoder(&mut self) -> Self::Decoder {
        RawCodec
    }
}

impl tonic::codec::Encoder for RawCodec {
    type Item = Vec<u8>;
    type Error = tonic::Status;

    fn encode(
        &mut self,
        item: Vec<u8>,
        dst: &mut tonic::codec::EncodeBuf<'_>,
    ) -> Result<(), tonic::Status> {
        use prost::bytes::BufMut as _;
        dst.put_slice(&item);
        Ok(())
    }
}

impl tonic::codec::Decoder for RawCodec {
    type Item = Vec<u8>;
    type Error = tonic::Status;

    fn decode(
        &mut self,
        src: &mut tonic::codec::DecodeBuf<'_>,
    ) -> Result<Option<Vec<u8>>, tonic::Status> {
        use prost::bytes::Buf as _;
        Ok(Some(src.copy_to_bytes(src.remaining()).to_vec()))
    }
}

/// Field 1 (a string in every request) sent as a varint: no request decodes from it.
const UNDECODABLE: &[u8] = &[0x08, 0x01, 0x0a, 0xff];

async fn raw_unary(
    channel: tonic::transport::Channel,
    method: &str,
    body: Vec<u8>,
) -> tonic::Status {
    let mut grpc = tonic::client::Grpc::new(channel);
    grpc.ready().await.unwrap();
    let path = format!("/t2reward.v1.RewardService/{method}")
        .parse()
        .unwrap();
    grpc.unary(tonic::Request::new(body), path, RawCodec)
        .await
        .unwrap_err()
}

#[tokio::test]
async fn messages_that_cannot_be_decoded_get_the_clients_codes() {
    let server =
        ServedBinary::start(BINARY, &[("T2REWARD_LIMITS__MAX_IMAGE_BYTES", "65536")]).await;
    let channel = common::channel(&server).await;

    let status = raw_unary(channel.clone(), "GetEpisode", UNDECODABLE.to_vec()).await;
    assert_eq!(status.code(), Code::InvalidArgument, "{status:?}");
    assert_eq!(
        status.metadata().get("t2reward-error").unwrap(),
        "undecodable_message"
    );

    let status = raw_unary(channel.clone(), "OpenEpisode", vec![0; 4 << 20]).await;
    assert_eq!(status.code(), Code::ResourceExhausted, "{status:?}");
    assert_eq!(
        status.metadata().get("t2reward-error").unwrap(),
        "message_too_large"
    );

    // In a stream: after a good frame, bytes that are no frame end it with the client's
    // error, never with OK.
    let mut client = RewardServiceClient::new(channel.clone());
    let id = client
        .open_episode(common::inside_episode(10))
        .await
        .unwrap()
        .into_inner()
        .episode_id;
    let good = pb::StreamFramesRequest {
        episode_id: id,
        frame: Some(common::moving_frame(0)),
    };
    let messages = vec![prost::Message::encode_to_vec(&good), UNDECODABLE.to_vec()];
    let mut grpc = tonic::client::Grpc::new(channel);
    grpc.ready().await.unwrap();
    let path = "/t2reward.v1.RewardService/StreamFrames".parse().unwrap();
    let outcome = grpc
        .streaming(
            tonic::Request::new(tokio_stream::iter(messages)),
            path,
            RawCodec,
        )
        .await;
    let status = match outcome {
        Err(status) => status,
        Ok(response) => {
            let mut replies = response.into_inner();
            loop {
                match replies.message().await {
                    Ok(Some(_)) => {}
                    Ok(None) => panic!("the stream ended with OK"),
                    Err(status) => break status,
                }
            }
        }
    };
    assert_eq!(status.code(), Code::InvalidArgument, "{status:?}");
    server.stop().await;
}
