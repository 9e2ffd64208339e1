//! Shared by the integration tests: a real server on 127.0.0.1:0 and clients on it.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

pub mod served_binary;
pub mod vlm_scene;

use std::net::SocketAddr;

use t2reward_proto::v1::reward_service_client::RewardServiceClient;
use t2reward_server::config::Config;
use t2reward_server::server::{BoundServer, ServerHandle};
use tonic::transport::{Channel, Endpoint};

/// Starts a server with `adjust` applied to a default config on ephemeral ports.
pub async fn start_with(adjust: impl FnOnce(&mut Config)) -> ServerHandle {
    let mut config = Config {
        grpc_addr: SocketAddr::from(([127, 0, 0, 1], 0)),
        metrics_addr: SocketAddr::from(([127, 0, 0, 1], 0)),
        ..Config::default()
    };
    adjust(&mut config);
    BoundServer::bind(config).await.unwrap().start().unwrap()
}

pub async fn start() -> ServerHandle {
    start_with(|_| {}).await
}

/// A server under test: one in this process, or the real binary as a child.
pub trait Served {
    /// host:port of the gRPC API.
    fn grpc_addr(&self) -> String;
    /// host:port of `/metrics`.
    fn metrics_addr(&self) -> String;
    /// Stops it and waits until it has stopped.
    fn stop(self) -> impl std::future::Future<Output = ()>;
}

impl Served for ServerHandle {
    fn grpc_addr(&self) -> String {
        ServerHandle::grpc_addr(self).to_string()
    }
    fn metrics_addr(&self) -> String {
        ServerHandle::metrics_addr(self).to_string()
    }
    async fn stop(self) {
        self.shutdown().await;
    }
}

impl Served for served_binary::ServedBinary {
    fn grpc_addr(&self) -> String {
        self.grpc_addr.clone()
    }
    fn metrics_addr(&self) -> String {
        self.metrics_addr.clone()
    }
    async fn stop(mut self) {
        self.sigterm().await;
        let _ = self.child.wait().await;
    }
}

pub async fn channel(server: &impl Served) -> Channel {
    Endpoint::from_shared(format!("http://{}", server.grpc_addr()))
        .unwrap()
        .connect()
        .await
        .unwrap()
}

pub async fn client(server: &impl Served) -> RewardServiceClient<Channel> {
    RewardServiceClient::new(channel(server).await)
}

/// GET /metrics over real HTTP, as Prometheus would scrape it.
pub async fn scrape(server: &impl Served) -> String {
    scrape_addr(&server.metrics_addr()).await
}

/// GET /metrics of the exporter at `addr` (host:port); the whole HTTP response.
pub async fn scrape_addr(addr: &str) -> String {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let mut stream = tokio::net::TcpStream::connect(addr).await.unwrap();
    stream
        .write_all(b"GET /metrics HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\n\r\n")
        .await
        .unwrap();
    let mut response = String::new();
    stream.read_to_string(&mut response).await.unwrap();
    assert!(response.starts_with("HTTP/1.1 200"), "{response}");
    response
}

use t2reward_proto::v1 as pb;

/// The "inside" affordance of the demo relations, for `target` in `container`.
pub fn inside_program(container: &str) -> String {
    format!(
        "def satisfied(boxes):\n    c = boxes[\"{container}\"]\n    return shrink(c, 0.2 * c.width, 0.2 * c.height)\n\n\
         def unsatisfied(boxes):\n    return workspace() - satisfied(boxes)\n"
    )
}

pub fn bbox(x1: f32, y1: f32, x2: f32, y2: f32) -> pb::BoundingBox {
    pb::BoundingBox { x1, y1, x2, y2 }
}

pub fn detection(label: &str, b: pb::BoundingBox) -> pb::Detection {
    pb::Detection {
        label: label.into(),
        r#box: Some(b),
        score: 0.9,
        label_index: None,
    }
}

/// An episode whose whole plan the client gives (no VLM stage runs): one subgoal,
/// "the red cube is inside the red bowl", not yet satisfied, on a 640x480 image.
pub fn inside_episode(seed: u64) -> pb::OpenEpisodeRequest {
    pb::OpenEpisodeRequest {
        task: "Put the red cube in the red bowl".into(),
        image_size: Some(pb::ImageSize {
            width: 640,
            height: 480,
        }),
        plan: Some(pb::PlanOverrides {
            objects: vec!["red cube".into(), "red bowl".into()],
            subgoals: vec![pb::SubgoalSpec {
                text: "The red cube is inside the red bowl.".into(),
                target: "red cube".into(),
                references: vec!["red bowl".into()],
            }],
            initial_status: vec![false],
            affordances: vec![inside_program("red bowl")],
        }),
        filter: Some(pb::FilterSettings {
            seed: Some(seed),
            ..Default::default()
        }),
        initial_detections: vec![
            detection("red cube", bbox(100.0, 300.0, 130.0, 330.0)),
            detection("red bowl", bbox(400.0, 250.0, 500.0, 330.0)),
        ],
        ..Default::default()
    }
}

/// Frame `i` of 60 in which the cube slides from (115, 315) into the bowl's centre
/// (450, 290) over the first 40 frames and then rests; every 5th frame is a decision.
pub fn moving_frame(i: u64) -> pb::Frame {
    let t = (i as f32 / 40.0).min(1.0);
    let (cx, cy) = (115.0 + t * (450.0 - 115.0), 315.0 + t * (290.0 - 315.0));
    pb::Frame {
        index: i,
        detections: vec![
            detection("red cube", bbox(cx - 15.0, cy - 15.0, cx + 15.0, cy + 15.0)),
            detection("red bowl", bbox(400.0, 250.0, 500.0, 330.0)),
        ],
        decision: i % 5 == 4,
    }
}

/// A PNG of `width` x `height` gray pixels.
pub fn png(width: u32, height: u32) -> Vec<u8> {
    let image = image::RgbImage::from_pixel(width, height, image::Rgb([128, 128, 128]));
    let mut bytes = std::io::Cursor::new(Vec::new());
    image.write_to(&mut bytes, image::ImageFormat::Png).unwrap();
    bytes.into_inner()
}

/// The `openai` backend at `url` (the fake VLM's), answering fast enough for tests:
/// 2 s per request, two quick retries, and a breaker that opens after two failed
/// requests for [`BREAKER_COOL_DOWN`].
pub fn fake_vlm_config(url: &str) -> t2reward_vlm::config::VlmConfig {
    use std::time::Duration;
    t2reward_vlm::config::VlmConfig {
        backend: t2reward_vlm::config::BackendKind::Openai,
        base_url: Some(url.to_owned()),
        model: Some(t2reward_fake_vlm::MODEL.to_owned()),
        timeout: Duration::from_secs(2),
        retries: 2,
        retry_base_delay: Duration::from_millis(5),
        retry_max_delay: Duration::from_millis(50),
        breaker: t2reward_vlm::circuit_breaker::BreakerConfig {
            failures: 2,
            window: Duration::from_secs(60),
            cool_down: BREAKER_COOL_DOWN,
        },
        ..t2reward_vlm::config::VlmConfig::default()
    }
}

/// [`fake_vlm_config`] as the environment of a `t2reward serve` child process.
pub fn fake_vlm_env(url: &str) -> Vec<(&'static str, String)> {
    vec![
        ("T2REWARD_VLM__BACKEND", "openai".into()),
        ("T2REWARD_VLM__BASE_URL", url.to_owned()),
        ("T2REWARD_VLM__MODEL", t2reward_fake_vlm::MODEL.to_owned()),
        ("T2REWARD_VLM__TIMEOUT", "2s".into()),
        ("T2REWARD_VLM__RETRIES", "2".into()),
        ("T2REWARD_VLM__RETRY_BASE_DELAY", "5ms".into()),
        ("T2REWARD_VLM__RETRY_MAX_DELAY", "50ms".into()),
        ("T2REWARD_VLM__BREAKER__FAILURES", "2".into()),
        ("T2REWARD_VLM__BREAKER__WINDOW", "60s".into()),
        (
            "T2REWARD_VLM__BREAKER__COOL_DOWN",
            humantime_serde::re::humantime::format_duration(BREAKER_COOL_DOWN).to_string(),
        ),
    ]
}

/// How long the breaker of [`fake_vlm_config`] stays open.
pub const BREAKER_COOL_DOWN: std::time::Duration = std::time::Duration::from_secs(1);

/// Starts a server whose VLM is the fake at `url`, then applies `adjust`.
pub async fn start_with_vlm(url: &str, adjust: impl FnOnce(&mut Config)) -> ServerHandle {
    let vlm = fake_vlm_config(url);
    start_with(|config| {
        config.vlm = vlm;
        adjust(config);
    })
    .await
}

/// An episode the VLM plans: the PlaceSameColor task, its first frame and detections.
pub fn place_same_color_episode() -> pb::OpenEpisodeRequest {
    use t2reward_fake_vlm::scene;
    pb::OpenEpisodeRequest {
        task: scene::TASK.into(),
        image: png(scene::WIDTH, scene::HEIGHT),
        initial_detections: scene_detections(),
        ..Default::default()
    }
}

/// The detections of the PlaceSameColor scene's first frame.
pub fn scene_detections() -> Vec<pb::Detection> {
    t2reward_fake_vlm::scene::DETECTIONS
        .iter()
        .map(|(label, [x1, y1, x2, y2])| detection(label, bbox(*x1, *y1, *x2, *y2)))
        .collect()
}

/// `message` as a request with a `grpc-timeout` of `timeout`.
pub fn with_deadline<T>(message: T, timeout: std::time::Duration) -> tonic::Request<T> {
    let mut request = tonic::Request::new(message);
    request.set_timeout(timeout);
    request
}

/// The overall health status the server reports.
pub async fn health(
    server: &impl Served,
) -> tonic_health::pb::health_check_response::ServingStatus {
    let mut health = tonic_health::pb::health_client::HealthClient::new(channel(server).await);
    health
        .check(tonic_health::pb::HealthCheckRequest {
            service: String::new(),
        })
        .await
        .unwrap()
        .into_inner()
        .status()
}

/// GetEpisode of `episode_id` without the trace.
pub fn get_request(episode_id: &str) -> pb::GetEpisodeRequest {
    pb::GetEpisodeRequest {
        episode_id: episode_id.to_owned(),
        include_trace: false,
    }
}

/// PushFrames of `frames` to `episode_id`.
pub fn push_request(episode_id: &str, frames: Vec<pb::Frame>) -> pb::PushFramesRequest {
    pb::PushFramesRequest {
        episode_id: episode_id.to_owned(),
        frames,
    }
}

/// CloseEpisode of `episode_id`.
pub fn close_request(episode_id: &str) -> pb::CloseEpisodeRequest {
    pb::CloseEpisodeRequest {
        episode_id: episode_id.to_owned(),
    }
}

/// OpenEpisode of `request`, which must succeed.
pub async fn open(
    client: &mut RewardServiceClient<Channel>,
    request: pb::OpenEpisodeRequest,
) -> pb::OpenEpisodeResponse {
    client.open_episode(request).await.unwrap().into_inner()
}

/// Opens [`inside_episode`] with `seed`; returns the episode's id.
pub async fn open_inside(client: &mut RewardServiceClient<Channel>, seed: u64) -> String {
    open(client, inside_episode(seed)).await.episode_id
}

/// PushFrames of `frames` to `episode_id`.
pub async fn push(
    client: &mut RewardServiceClient<Channel>,
    episode_id: &str,
    frames: Vec<pb::Frame>,
) -> Result<pb::PushFramesResponse, tonic::Status> {
    let pushed = client.push_frames(push_request(episode_id, frames)).await;
    pushed.map(tonic::Response::into_inner)
}

/// GetEpisode of `episode_id` without the trace, which must succeed.
pub async fn episode_state(
    client: &mut RewardServiceClient<Channel>,
    episode_id: &str,
) -> pb::GetEpisodeResponse {
    client
        .get_episode(get_request(episode_id))
        .await
        .unwrap()
        .into_inner()
}

/// CloseEpisode of `episode_id`, which must succeed; returns the episode's summary.
pub async fn close_summary(
    client: &mut RewardServiceClient<Channel>,
    episode_id: &str,
) -> pb::EpisodeSummary {
    let closed = client.close_episode(close_request(episode_id)).await;
    closed.unwrap().into_inner().summary.unwrap()
}

/// Every update a StreamFrames call of `requests` answers, which must all succeed.
pub async fn stream_all(
    client: &mut RewardServiceClient<Channel>,
    requests: Vec<pb::StreamFramesRequest>,
) -> Vec<pb::RewardUpdate> {
    let call = client.stream_frames(tokio_stream::iter(requests)).await;
    let mut updates = call.unwrap().into_inner();
    let mut received = Vec::new();
    while let Some(update) = updates.message().await.unwrap() {
        received.push(update);
    }
    received
}

/// The error a StreamFrames call ends with before any update, given the call's
/// result (taken as a result so that a client of any transport can make the call).
pub async fn stream_error(
    call: Result<tonic::Response<tonic::Streaming<pb::RewardUpdate>>, tonic::Status>,
) -> tonic::Status {
    call.unwrap().into_inner().message().await.unwrap_err()
}

/// Asserts that `status` has `code` and a message containing `part`.
pub fn assert_status(status: &tonic::Status, code: tonic::Code, part: &str) {
    assert_eq!(status.code(), code, "{}", status.message());
    assert!(
        status.message().contains(part),
        "expected {part:?} in {:?}",
        status.message()
    );
}

/// Asserts that `status` has `code` and a message starting with `prefix`.
pub fn assert_status_starts(status: &tonic::Status, code: tonic::Code, prefix: &str) {
    assert_status(status, code, prefix);
    assert!(
        status.message().starts_with(prefix),
        "expected {prefix:?} first in {:?}",
        status.message()
    );
}

/// The stable error kind the server puts in a status's metadata, if any.
pub fn error_kind(status: &tonic::Status) -> Option<&str> {
    status
        .metadata()
        .get(t2reward_server::grpc::status::ERROR_KIND_KEY)
        .and_then(|v| v.to_str().ok())
}

/// The StreamFrames requests of frames `0..count` of [`moving_frame`]'s path for
/// `episode_id`, named in the first request only, as a client streams them.
pub fn moving_frame_requests(episode_id: &str, count: u64) -> Vec<pb::StreamFramesRequest> {
    (0..count)
        .map(|i| pb::StreamFramesRequest {
            episode_id: if i == 0 {
                episode_id.to_owned()
            } else {
                String::new()
            },
            frame: Some(moving_frame(i)),
        })
        .collect()
}

/// An open StreamFrames call on one episode, answering a decision at every frame.
pub struct FrameStream {
    pub episode_id: String,
    tx: tokio::sync::mpsc::Sender<pb::StreamFramesRequest>,
    updates: tonic::Streaming<pb::RewardUpdate>,
    next: u64,
}

impl FrameStream {
    /// Opens the stream of `episode_id`.
    pub async fn open(client: &mut RewardServiceClient<Channel>, episode_id: &str) -> Self {
        let (tx, rx) = tokio::sync::mpsc::channel(8);
        let updates = client
            .stream_frames(tokio_stream::wrappers::ReceiverStream::new(rx))
            .await
            .unwrap()
            .into_inner();
        Self {
            episode_id: episode_id.to_owned(),
            tx,
            updates,
            next: 0,
        }
    }

    /// Sends the next frame of [`moving_frame`]'s path as a decision; returns its reward.
    pub async fn step(&mut self) -> pb::RewardUpdate {
        let frame = pb::Frame {
            decision: true,
            ..moving_frame(self.next)
        };
        self.tx
            .send(pb::StreamFramesRequest {
                episode_id: self.episode_id.clone(),
                frame: Some(frame),
            })
            .await
            .unwrap();
        let update = self.updates.message().await.unwrap().unwrap();
        assert_eq!(update.frame_index, self.next);
        self.next += 1;
        update
    }

    /// The status the server ends the stream with while the client keeps it open.
    pub async fn end(&mut self) -> tonic::Status {
        self.updates.message().await.unwrap_err()
    }
}
