//! A server over the fake VLM, with an episode whose plan the client gave opened and
//! streaming before any fault is injected: what the VLM fault tests start from.

use std::time::Duration;

use t2reward_fake_vlm::FakeVlm;
use t2reward_proto::v1 as pb;
use t2reward_proto::v1::reward_service_client::RewardServiceClient;
use t2reward_server::config::Config;
use t2reward_server::server::ServerHandle;
use tonic::Code;
use tonic::transport::Channel;
use tonic_health::pb::health_check_response::ServingStatus;

use super::served_binary::ServedBinary;
use super::{FrameStream, Served};

/// The client's deadline for a setup that fails.
pub const DEADLINE: Duration = Duration::from_secs(5);

/// A server over a fake VLM, with an episode whose plan the client gave (no VLM) opened
/// and streaming before any fault.
pub struct VlmScene<S: Served = ServerHandle> {
    pub vlm: FakeVlm,
    pub server: S,
    pub client: RewardServiceClient<Channel>,
    pub bystander: FrameStream,
}

impl VlmScene {
    pub async fn start() -> Self {
        Self::start_with(|_| {}).await
    }

    pub async fn start_with(adjust: impl FnOnce(&mut Config)) -> Self {
        let vlm = FakeVlm::start().await;
        let server = super::start_with_vlm(&vlm.openai_url(), adjust).await;
        Self::over(vlm, server).await
    }
}

impl VlmScene<ServedBinary> {
    /// The scene around the real binary in its own process (so its metrics are its
    /// own), configured through the environment: [`super::fake_vlm_env`], then `env`.
    pub async fn served(env: &[(&'static str, String)]) -> Self {
        let vlm = FakeVlm::start().await;
        let mut vars = super::fake_vlm_env(&vlm.openai_url());
        vars.extend(env.iter().cloned());
        let vars: Vec<(&str, &str)> = vars.iter().map(|(k, v)| (*k, v.as_str())).collect();
        let server = ServedBinary::start(env!("CARGO_BIN_EXE_t2reward"), &vars).await;
        Self::over(vlm, server).await
    }
}

impl<S: Served> VlmScene<S> {
    /// The scene around a server already started over `vlm`.
    pub async fn over(vlm: FakeVlm, server: S) -> Self {
        let mut client = super::client(&server).await;
        let id = super::open_inside(&mut client, 3).await;
        let mut bystander = FrameStream::open(&mut client, &id).await;
        bystander.step().await;
        assert_eq!(vlm.requests(), 0, "the client-given plan asks no VLM");
        Self {
            vlm,
            server,
            client,
            bystander,
        }
    }

    /// OpenEpisode of the PlaceSameColor task, planned by the VLM, with `deadline`.
    pub async fn open(
        &mut self,
        deadline: Duration,
    ) -> Result<pb::OpenEpisodeResponse, tonic::Status> {
        let request = super::with_deadline(super::place_same_color_episode(), deadline);
        // A guard against a hang only; the status is what the test checks.
        tokio::time::timeout(deadline * 3, self.client.open_episode(request))
            .await
            .expect("OpenEpisode returned")
            .map(tonic::Response::into_inner)
    }

    /// The setup fails with `code` and the stable error kind `kind`; returns the message.
    pub async fn open_fails(&mut self, deadline: Duration, code: Code, kind: &str) -> String {
        let status = self.open(deadline).await.unwrap_err();
        assert_eq!(status.code(), code, "{}", status.message());
        assert_eq!(
            super::error_kind(&status),
            Some(kind),
            "{}",
            status.message()
        );
        status.message().to_owned()
    }

    /// Health SERVING, and the bystander's stream still answers.
    pub async fn assert_healthy(&mut self) {
        assert_eq!(super::health(&self.server).await, ServingStatus::Serving);
        for _ in 0..3 {
            let update = self.bystander.step().await;
            assert!(update.reward.is_finite());
        }
    }

    /// [`VlmScene::assert_healthy`], and once the VLM behaves a VLM-planned episode opens
    /// (after `wait`: the breaker's cool-down when it opened).
    pub async fn assert_healthy_after_recovery(mut self, wait: Duration) {
        self.assert_healthy().await;
        self.vlm
            .script(|s| *s = t2reward_fake_vlm::Script::default());
        tokio::time::sleep(wait).await;
        let opened = self.open(Duration::from_secs(30)).await.unwrap();
        assert_eq!(opened.plan.unwrap().subgoals.len(), 3);
        self.server.stop().await;
    }
}
