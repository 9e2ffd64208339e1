//! A client that probes or misuses the service, against the real binary configured as
//! it is deployed (through `T2REWARD_*` variables): each test reproduces one way a
//! client could learn, bloat or bypass something, and asserts that it no longer can.

use std::time::Duration;

use t2reward_proto::v1 as pb;
use t2reward_proto::v1::reward_service_client::RewardServiceClient;
use tonic::Code;
use tonic::transport::Channel;
use tonic_health::pb::health_check_response::ServingStatus;

use crate::auth_tokens::with_token;
use crate::common::served_binary::{self, ServedBinary};
use crate::common::{self, Served as _, assert_status, assert_status_starts, error_kind};

const BINARY: &str = env!("CARGO_BIN_EXE_t2reward");

/// The longest status message a client should ever see for one bad value.
const SHORT_MESSAGE: usize = 512;

/// The status OpenEpisode of `request` is refused with, checked to be `code` and to
/// start with `prefix`.
async fn refused(
    client: &mut RewardServiceClient<Channel>,
    request: pb::OpenEpisodeRequest,
    code: Code,
    prefix: &str,
) -> tonic::Status {
    let status = client.open_episode(request).await.unwrap_err();
    assert_status_starts(&status, code, prefix);
    status
}

/// Asserts that `status` is short enough to send, whatever the client sent.
fn assert_short(status: &tonic::Status) {
    let length = status.message().len();
    assert!(length < SHORT_MESSAGE, "a {length}-byte message");
}

#[tokio::test]
async fn tokens_from_the_environment_guard_the_api() {
    let server = ServedBinary::start(BINARY, &[("T2REWARD_AUTH__TOKENS", r#"["actor-a"]"#)]).await;
    let channel = common::channel(&server).await;
    let mut anonymous = RewardServiceClient::new(channel.clone());
    let request = common::inside_episode(1);
    refused(&mut anonymous, request, Code::Unauthenticated, "").await;
    with_token(channel, "actor-a")
        .open_episode(common::inside_episode(1))
        .await
        .unwrap();
    server.stop().await;
}

#[tokio::test]
async fn settings_that_cannot_be_applied_stop_the_start() {
    let cases: &[(&[(&str, &str)], &str)] = &[
        (
            &[
                ("T2REWARD_TLS__CERT", "/nonexistent/t2reward-cert.pem"),
                ("T2REWARD_TLS__KEY", "/nonexistent/t2reward-key.pem"),
            ],
            "/nonexistent/t2reward-cert.pem",
        ),
        (
            &[("T2REWARD_AUTH__TOKEN_FILE", "/nonexistent/t2reward-tokens")],
            "auth.token_file /nonexistent/t2reward-tokens",
        ),
        (
            &[("T2REWARD_EPISODES__SWEEP_INTERVAL", "1ns")],
            "episodes.sweep_interval: must be at least 100ms, got 1ns",
        ),
        (
            &[
                ("T2REWARD_SHUTDOWN__GRACE_PERIOD", "30s"),
                ("T2REWARD_SHUTDOWN__DRAIN_TIMEOUT", "6s"),
            ],
            "shutdown.grace_period: must not be longer than shutdown.drain_timeout",
        ),
    ];
    let args = [
        "serve",
        "--grpc-addr",
        "127.0.0.1:0",
        "--metrics-addr",
        "127.0.0.1:0",
    ];
    let garbage = std::env::temp_dir().join(format!("t2reward-not-pem-{}", std::process::id()));
    std::fs::write(&garbage, "not a certificate").unwrap();
    let garbage = garbage.display().to_string();
    let not_pem = [
        ("T2REWARD_TLS__CERT", garbage.as_str()),
        ("T2REWARD_TLS__KEY", &garbage),
    ];
    let not_pem_says = format!("{garbage}: no PEM block");
    let cases = cases
        .iter()
        .copied()
        .chain([(&not_pem[..], not_pem_says.as_str())]);
    for (env, says) in cases {
        let output = served_binary::run_to_exit(BINARY, &args, env).await;
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success(), "{env:?} started");
        assert!(stderr.contains(says), "{env:?}: {says:?} not in {stderr}");
    }
    std::fs::remove_file(garbage).unwrap();
}

#[tokio::test]
async fn a_foreign_token_learns_nothing_of_a_closed_episode() {
    let tokens = [("T2REWARD_AUTH__TOKENS", r#"["actor-a", "actor-b"]"#)];
    let server = ServedBinary::start(BINARY, &tokens).await;
    let channel = common::channel(&server).await;
    let mut a = with_token(channel.clone(), "actor-a");
    let mut b = with_token(channel, "actor-b");
    let id = a
        .open_episode(common::inside_episode(2))
        .await
        .unwrap()
        .into_inner()
        .episode_id;
    a.close_episode(common::close_request(&id)).await.unwrap();

    let owner = a.get_episode(common::get_request(&id)).await.unwrap_err();
    assert_status(&owner, Code::NotFound, "it was closed");

    // Another token gets exactly what an id nobody ever opened gets.
    let unknown_id = "0123456789abcdef0123456789abcdef";
    let foreign = b.get_episode(common::get_request(&id)).await.unwrap_err();
    let unknown = b.get_episode(common::get_request(unknown_id)).await;
    let unknown = unknown.unwrap_err();
    assert_eq!(foreign.code(), Code::NotFound);
    assert_eq!(
        foreign.message().replace(&id, "ID"),
        unknown.message().replace(unknown_id, "ID")
    );
    assert_eq!(error_kind(&foreign), error_kind(&unknown));
    server.stop().await;
}

#[tokio::test]
async fn huge_values_are_not_echoed_whole() {
    let server = ServedBinary::start(BINARY, &[]).await;
    let mut client = common::client(&server).await;
    let huge = "x".repeat(1 << 20);

    let status = client.get_episode(common::get_request(&huge)).await;
    let status = status.unwrap_err();
    assert_status_starts(&status, Code::InvalidArgument, "episode_id: expected");
    assert_short(&status);

    let mut request = common::inside_episode(3);
    request.labels.insert(huge, "v".into());
    let status = refused(&mut client, request, Code::InvalidArgument, "labels[\"xxx").await;
    assert_short(&status);

    let mut request = common::inside_episode(4);
    request.vlm_backend = "y".repeat(1 << 20);
    let status = refused(&mut client, request, Code::InvalidArgument, "vlm_backend").await;
    assert_short(&status);
    let says = "this server has \"rules\"";
    assert!(status.message().ends_with(says), "{}", status.message());

    let mut request = common::inside_episode(5);
    request.image = b"not an image at all".to_vec();
    let status = refused(&mut client, request, Code::InvalidArgument, "image: ").await;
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
    let invalid = Code::InvalidArgument;

    // No image, only a declared size: it is held to the pixel limit all the same.
    let mut request = common::inside_episode(6);
    request.image_size = Some(pb::ImageSize {
        width: u32::MAX,
        height: u32::MAX,
    });
    refused(
        &mut client,
        request,
        invalid,
        "image_size: is 4294967295x4294967295",
    )
    .await;

    // Weights this large would make every reward infinite.
    let mut request = common::inside_episode(7);
    request.filter.as_mut().unwrap().subgoal_weights = vec![1.7e308];
    let says = "filter.subgoal_weights: expected weights in [0, 1e6]";
    refused(&mut client, request, invalid, says).await;

    let mut request = common::inside_episode(8);
    request.filter.as_mut().unwrap().trace_length = Some(100_000);
    let says = "filter.trace_length: expected at most 10000 rows";
    refused(&mut client, request, invalid, says).await;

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
        let says = format!("{field}: is 1048576 bytes long");
        refused(&mut client, request, invalid, &says).await;
    }
    server.stop().await;
}

#[tokio::test]
async fn affordance_check_reads_no_further_than_a_program_may_be() {
    let args = ["affordance", "check", "/dev/zero", "--labels", "red cube"];
    let output = served_binary::run_to_exit(BINARY, &args, &[]).await;
    assert!(!output.status.success(), "{output:?}");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("longer than 16384 bytes"), "{stderr}");
}

#[tokio::test]
async fn a_task_cannot_forge_text_log_lines() {
    let (_child, mut lines) = served_binary::spawn(BINARY, "text", &[]);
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
    common::open(&mut RewardServiceClient::new(channel), request).await;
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
    let id = common::open_inside(&mut client, 9).await;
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
    let says = "detections: has 65536 entries, at most 256";
    assert_status_starts(&status, Code::InvalidArgument, says);

    let distinct: Vec<pb::Detection> = (0..100).map(|i| cube(format!("object {i}"))).collect();
    let status = client.recheck(recheck(distinct)).await.unwrap_err();
    let says = "100 distinct labels, more than the 64 objects";
    assert_status(&status, Code::InvalidArgument, says);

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
    let wait = Duration::from_secs(20);
    // Twice as many as the server holds: a closed episode's stream does not keep it.
    let mut ended = Vec::new();
    for seed in 0..4 {
        let id = common::open_inside(&mut client, seed).await;
        let mut stream = common::FrameStream::open(&mut client, &id).await;
        stream.step().await;
        common::close_summary(&mut client, &id).await;
        let status = tokio::time::timeout(wait, stream.end())
            .await
            .expect("the stream ends with its episode, without another frame");
        assert_status(&status, Code::NotFound, "it was closed");
        assert_eq!(error_kind(&status), Some("episode_closed"));
        ended.push(stream);
    }
    let id = common::open_inside(&mut client, 9).await;
    let mut idle = common::FrameStream::open(&mut client, &id).await;
    idle.step().await;
    let status = tokio::time::timeout(wait, idle.end())
        .await
        .expect("an idle stream ends when its episode expires");
    assert_status(&status, Code::NotFound, "it was expired");
    assert_eq!(error_kind(&status), Some("episode_expired"));
    let scrape = common::scrape(&server).await;
    let idle_gauge = "t2reward_episodes_active 0";
    assert!(scrape.lines().any(|l| l == idle_gauge), "{scrape}");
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
    assert_status(&status, Code::InvalidArgument, "could not be decoded");
    assert_eq!(error_kind(&status), Some("undecodable_message"));

    let status = raw_unary(channel.clone(), "OpenEpisode", vec![0; 4 << 20]).await;
    assert_status(&status, Code::ResourceExhausted, "too large");
    assert_eq!(error_kind(&status), Some("message_too_large"));

    // In a stream: after a good frame, bytes that are no frame end it with the client's
    // error, never with OK.
    let mut client = RewardServiceClient::new(channel.clone());
    let id = common::open_inside(&mut client, 10).await;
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
    assert_status(&status, Code::InvalidArgument, "could not be decoded");
    server.stop().await;
}

/// The costliest affordance program the language allows, for the red cube.
const COSTLY_PROGRAM: &str = include_str!("../../../affordance/fixtures/costly.py");

/// An episode of `subgoals` copies of [`COSTLY_PROGRAM`] tracked with `particles`.
fn costly_episode(subgoals: usize, particles: u32) -> pb::OpenEpisodeRequest {
    let mut request = common::inside_episode(3);
    let plan = request.plan.as_mut().unwrap();
    plan.subgoals = (0..subgoals)
        .map(|i| pb::SubgoalSpec {
            text: format!("Costly relation {i} holds."),
            ..plan.subgoals[0].clone()
        })
        .collect();
    plan.initial_status = vec![false; subgoals];
    plan.affordances = vec![COSTLY_PROGRAM.to_owned(); subgoals];
    request.filter.as_mut().unwrap().particles = Some(particles);
    request
}

/// 1024 frames of the moving cube, every fifth a decision.
fn long_batch(episode_id: &str) -> pb::PushFramesRequest {
    let frames = (0..1024)
        .map(|i| common::moving_frame(i % 60 + 60 * (i / 60)))
        .collect();
    common::push_request(episode_id, frames)
}

#[tokio::test]
async fn a_plan_too_costly_per_frame_is_refused_naming_the_limit() {
    let server = ServedBinary::start(BINARY, &[]).await;
    let mut client = common::client(&server).await;
    let says = "plan: one frame of this plan costs up to";
    let status = refused(
        &mut client,
        costly_episode(32, 10_000),
        Code::InvalidArgument,
        says,
    )
    .await;
    assert_status(
        &status,
        Code::InvalidArgument,
        "limits.max_frame_cost = 4000000",
    );
    // Just under the limit is served.
    common::open(&mut client, costly_episode(6, 3_000)).await;
    server.stop().await;
}

#[tokio::test]
async fn costly_frames_stall_no_one_and_stop_with_their_call() {
    let server = ServedBinary::start(BINARY, &[]).await;
    let mut client = common::client(&server).await;
    let costly = common::open(&mut client, costly_episode(6, 3_000))
        .await
        .episode_id;
    let normal = common::open_inside(&mut client, 4).await;

    // A batch that takes seconds, given up by its client after half a second.
    let batch = {
        let mut client = client.clone();
        let request = common::with_deadline(long_batch(&costly), Duration::from_millis(500));
        tokio::spawn(async move { client.push_frames(request).await })
    };
    tokio::time::sleep(Duration::from_millis(100)).await;
    // Meanwhile health and every other episode answer.
    let answered = Duration::from_secs(5);
    let health = tokio::time::timeout(answered, common::health(&server)).await;
    assert_eq!(health.expect("health answers"), ServingStatus::Serving);
    let push = common::push(
        &mut client,
        &normal,
        (0..5).map(common::moving_frame).collect(),
    );
    let pushed = tokio::time::timeout(answered, push).await;
    assert_eq!(
        pushed
            .expect("another episode answers")
            .unwrap()
            .frames_seen,
        5
    );

    let status = batch.await.unwrap().unwrap_err();
    assert!(
        matches!(status.code(), Code::DeadlineExceeded | Code::Cancelled),
        "{status:?}"
    );
    // Once the call is given up, its remaining frames are not applied.
    let seen = |state: pb::GetEpisodeResponse| state.counters.unwrap().frames;
    let after_cancel = seen(common::episode_state(&mut client, &costly).await);
    tokio::time::sleep(Duration::from_secs(1)).await;
    let later = seen(common::episode_state(&mut client, &costly).await);
    assert_eq!(after_cancel, later, "frames applied after the cancel");
    assert!(later < 1024, "{later} frames");
    server.stop().await;
}

#[tokio::test]
async fn the_drain_ends_within_its_timeout_whatever_is_in_flight() {
    let mut server = ServedBinary::start(
        BINARY,
        &[
            ("T2REWARD_SHUTDOWN__GRACE_PERIOD", "500ms"),
            ("T2REWARD_SHUTDOWN__DRAIN_TIMEOUT", "2s"),
        ],
    )
    .await;
    let mut client = common::client(&server).await;
    let costly = common::open(&mut client, costly_episode(6, 3_000))
        .await
        .episode_id;
    let batch = {
        let mut client = client.clone();
        let request = long_batch(&costly);
        tokio::spawn(async move { client.push_frames(request).await })
    };
    tokio::time::sleep(Duration::from_millis(200)).await;
    let started = std::time::Instant::now();
    server.sigterm().await;
    tokio::time::sleep(Duration::from_millis(100)).await;
    let health = tokio::time::timeout(Duration::from_secs(2), common::health(&server)).await;
    assert_eq!(health.expect("health answers"), ServingStatus::NotServing);
    let exit = tokio::time::timeout(Duration::from_secs(20), server.child.wait())
        .await
        .expect("the process exits")
        .unwrap();
    let took = started.elapsed();
    assert!(exit.success(), "{exit:?}");
    // Two seconds of drain and half a second for blocking work to see it; the bound
    // leaves room for a loaded machine and is still far under the batch's own time.
    assert!(took < Duration::from_secs(10), "the drain took {took:?}");
    let status = batch.await.unwrap().unwrap_err();
    assert!(
        matches!(
            status.code(),
            Code::Unavailable | Code::Cancelled | Code::Unknown
        ),
        "{status:?}"
    );
}

#[tokio::test]
async fn a_client_that_never_reads_holds_back_only_its_own_stream() {
    // The unread rewards keep the connection busy at the end: the drain cuts it off.
    let server = ServedBinary::start(BINARY, &[("T2REWARD_SHUTDOWN__DRAIN_TIMEOUT", "1s")]).await;
    // A small receive window per stream, so that the rewards nobody reads fill it soon.
    let channel = tonic::transport::Endpoint::from_shared(format!("http://{}", server.grpc_addr))
        .unwrap()
        .initial_stream_window_size(16 * 1024)
        .connect()
        .await
        .unwrap();
    let mut client = RewardServiceClient::new(channel);
    let deaf = common::open_inside(&mut client, 1).await;
    let polite = common::open_inside(&mut client, 2).await;

    // The deaf stream sends decision frames and never reads a reward, until flow
    // control stops its sending.
    let (tx, rx) = tokio::sync::mpsc::channel(1);
    let unread = client
        .stream_frames(tokio_stream::wrappers::ReceiverStream::new(rx))
        .await
        .unwrap();
    let mut sent = 0u64;
    loop {
        let frame = pb::Frame {
            decision: true,
            ..common::moving_frame(sent)
        };
        let request = pb::StreamFramesRequest {
            episode_id: deaf.clone(),
            frame: Some(frame),
        };
        match tokio::time::timeout(Duration::from_secs(2), tx.send(request)).await {
            Ok(sent_ok) => sent_ok.unwrap(),
            Err(_) => break,
        }
        sent += 1;
        assert!(sent < 1_000_000, "nothing held the deaf stream back");
    }
    // Its neighbour on the same connection carries on.
    let mut stream = common::FrameStream::open(&mut client, &polite).await;
    for _ in 0..20 {
        stream.step().await;
    }
    common::episode_state(&mut client, &deaf).await;
    drop((tx, unread, stream));
    server.stop().await;
}

/// The HTTP/2 client preface.
const PREFACE: &[u8] = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n";

/// Reads `socket` until the server closes it; panics if that takes over `within`.
async fn closed_within(socket: &mut tokio::net::TcpStream, within: Duration, what: &str) {
    use tokio::io::AsyncReadExt as _;
    let mut sink = vec![0u8; 64 * 1024];
    let until_closed = async {
        loop {
            match socket.read(&mut sink).await {
                Ok(0) | Err(_) => break,
                Ok(_) => {}
            }
        }
    };
    tokio::time::timeout(within, until_closed)
        .await
        .unwrap_or_else(|_| panic!("{what}: still open after {within:?}"));
}

async fn connect(addr: &str) -> tokio::net::TcpStream {
    tokio::net::TcpStream::connect(addr).await.unwrap()
}

#[tokio::test]
async fn silent_and_half_open_connections_are_closed_on_both_ports() {
    use tokio::io::AsyncWriteExt as _;
    let server = ServedBinary::start(
        BINARY,
        &[
            ("T2REWARD_CONNECTIONS__HANDSHAKE_TIMEOUT", "1s"),
            ("T2REWARD_CONNECTIONS__KEEPALIVE_INTERVAL", "1s"),
            ("T2REWARD_CONNECTIONS__KEEPALIVE_TIMEOUT", "1s"),
            ("T2REWARD_CONNECTIONS__METRICS_IDLE_TIMEOUT", "1s"),
        ],
    )
    .await;
    let within = Duration::from_secs(10);
    // Nothing at all, and part of the preface or of a request line.
    for addr in [&server.grpc_addr, &server.metrics_addr] {
        let mut silent = connect(addr).await;
        closed_within(&mut silent, within, "a silent socket").await;
    }
    let mut partial = connect(&server.grpc_addr).await;
    partial.write_all(&PREFACE[..10]).await.unwrap();
    closed_within(&mut partial, within, "half a preface").await;
    let mut partial = connect(&server.metrics_addr).await;
    partial.write_all(b"GET /met").await.unwrap();
    closed_within(&mut partial, within, "half a request line").await;

    // A peer that opens HTTP/2 properly and then answers no ping.
    let mut deaf = connect(&server.grpc_addr).await;
    deaf.write_all(PREFACE).await.unwrap();
    deaf.write_all(&[0, 0, 0, 4, 0, 0, 0, 0, 0]).await.unwrap();
    tokio::time::sleep(Duration::from_secs(3)).await;
    closed_within(&mut deaf, within, "a peer answering no ping").await;

    // Request headers trickled a byte at a time, each in time for the idle deadline.
    let mut trickle = connect(&server.metrics_addr).await;
    let headers = format!("GET /metrics HTTP/1.1\r\nHost: {}\r\n", server.metrics_addr);
    let started = std::time::Instant::now();
    for byte in headers.bytes().cycle().take(60) {
        if trickle.write_all(&[byte]).await.is_err() {
            break;
        }
        tokio::time::sleep(Duration::from_millis(300)).await;
    }
    closed_within(&mut trickle, within, "trickled headers").await;
    assert!(
        started.elapsed() < Duration::from_secs(17),
        "the trickle was served to the end"
    );

    // A scrape, then silence on the kept-alive connection.
    let mut scraper = connect(&server.metrics_addr).await;
    let request = format!(
        "GET /metrics HTTP/1.1\r\nHost: {}\r\n\r\n",
        server.metrics_addr
    );
    scraper.write_all(request.as_bytes()).await.unwrap();
    closed_within(&mut scraper, within, "an idle metrics connection").await;

    // Well-behaved clients are still served.
    let mut client = common::client(&server).await;
    common::open_inside(&mut client, 1).await;
    assert!(
        common::scrape(&server)
            .await
            .contains("t2reward_episodes_active")
    );
    server.stop().await;
}

/// The value of SETTINGS_MAX_CONCURRENT_STREAMS in the server's first SETTINGS frame.
async fn advertised_max_streams(addr: &str) -> Option<u32> {
    use tokio::io::{AsyncReadExt as _, AsyncWriteExt as _};
    let mut socket = connect(addr).await;
    socket.write_all(PREFACE).await.unwrap();
    socket
        .write_all(&[0, 0, 0, 4, 0, 0, 0, 0, 0])
        .await
        .unwrap();
    let mut header = [0u8; 9];
    socket.read_exact(&mut header).await.unwrap();
    assert_eq!(header[3], 4, "the server's first frame is SETTINGS");
    let length =
        usize::from(header[0]) << 16 | usize::from(header[1]) << 8 | usize::from(header[2]);
    let mut payload = vec![0u8; length];
    socket.read_exact(&mut payload).await.unwrap();
    payload.chunks_exact(6).find_map(|setting| {
        (setting[..2] == [0, 3]).then(|| u32::from_be_bytes(setting[2..].try_into().unwrap()))
    })
}

#[tokio::test]
async fn a_connection_holds_a_bounded_number_of_streams() {
    let server = ServedBinary::start(BINARY, &[]).await;
    assert_eq!(advertised_max_streams(&server.grpc_addr).await, Some(256));
    server.stop().await;
    let server = ServedBinary::start(
        BINARY,
        &[("T2REWARD_CONNECTIONS__MAX_CONCURRENT_STREAMS", "8")],
    )
    .await;
    assert_eq!(advertised_max_streams(&server.grpc_addr).await, Some(8));
    server.stop().await;
}
