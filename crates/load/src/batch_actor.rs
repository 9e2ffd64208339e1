//! One vectorised actor: a StepBatch stream stepping its share of the episodes in
//! lock-step, one message per vector step with one frame per episode, as an SB3 VecEnv
//! or a gymnasium VectorEnv would through the service.

use std::sync::Arc;

use anyhow::Context;
use bytes::Bytes;
use t2reward_proto::v1 as pb;
use tokio::sync::mpsc;
use tokio::time::{Instant, sleep_until};
use tokio_stream::wrappers::ReceiverStream;
use tonic::Request;
use tonic::codec::Streaming;
use tonic::codegen::http::uri::PathAndQuery;
use tonic::transport::Channel;

use crate::codec::EncodedBatchCodec;
use crate::episode_stream::{StreamOutcome, StreamShared};
use crate::frame_encoder::FrameEncoder;
use crate::pacing::Pacing;

const STEP_BATCH: &str = "/t2reward.v1.RewardService/StepBatch";

/// Steps `episodes` together on one stream.
#[derive(Debug)]
pub struct BatchActor {
    pub channel: Channel,
    pub episodes: Vec<String>,
    /// The actor's position among all, for the latency shard.
    pub ordinal: usize,
    /// When each vector step is due (the first, which sets the stream up, at once).
    pub pacing: Pacing,
    /// Encodes the frames with objects by index.
    pub encoder: Arc<FrameEncoder>,
}

impl BatchActor {
    /// Sets the stream up with vector step 1, passes the start gate, then steps the
    /// rest, waiting for each reply before the next step.
    pub async fn run(self, shared: Arc<StreamShared>) -> anyhow::Result<StreamOutcome> {
        let started = Instant::now();
        let set_up = self.set_up(&shared).await;
        if set_up.is_ok() {
            shared.first_reward.record(self.ordinal, started.elapsed());
        }
        let start = shared.gate.pass().await;
        let (tx, mut replies) =
            set_up.with_context(|| format!("actor {}: setting up", self.ordinal))?;
        let n = self.episodes.len() as u64;
        let mut outcome = StreamOutcome {
            frames_sent: n,
            measured_frames: 0,
            rewards: n,
        };
        let stop_sending_at = start + shared.duration;
        for j in 2..=shared.frames {
            if Instant::now() >= stop_sending_at {
                break;
            }
            match self.pacing.due(start, j) {
                Some(due) => sleep_until(due).await,
                None if j == 2 => sleep_until(start).await,
                None => {}
            }
            let decision = shared.is_decision(j);
            let since = Instant::now();
            tx.send(self.step(j, decision))
                .await
                .map_err(|_| anyhow::anyhow!("the server ended the stream at step {j}"))?;
            outcome.frames_sent += n;
            outcome.measured_frames += n;
            let reply = next_reply(&mut replies).await?;
            outcome.rewards += self.check(&reply, j, decision, shared.subgoals)?;
            // One sample per vector step: every frame of it waited this long.
            shared.latency.record(self.ordinal, since.elapsed());
        }
        drop(tx);
        anyhow::ensure!(
            replies.message().await.map_err(status_error)?.is_none(),
            "a reply after the last step"
        );
        Ok(outcome)
    }

    fn step(&self, j: u64, decision: bool) -> Bytes {
        self.encoder
            .batch(self.episodes.iter().map(|id| (id.as_str(), j, decision)))
    }

    async fn set_up(
        &self,
        shared: &StreamShared,
    ) -> anyhow::Result<(mpsc::Sender<Bytes>, Streaming<pb::StepBatchResponse>)> {
        // The first step is queued before the call starts: a server may send its
        // response headers only with the first reply.
        let (tx, rx) = mpsc::channel(2);
        tx.send(self.step(1, true))
            .await
            .context("queueing the first step")?;
        let mut grpc = tonic::client::Grpc::new(self.channel.clone());
        grpc.ready().await.context("connection not ready")?;
        let response = grpc
            .streaming(
                Request::new(ReceiverStream::new(rx)),
                PathAndQuery::from_static(STEP_BATCH),
                EncodedBatchCodec::default(),
            )
            .await
            .map_err(status_error)?;
        let mut replies = response.into_inner();
        let first = next_reply(&mut replies).await?;
        self.check(&first, 1, true, shared.subgoals)?;
        Ok((tx, replies))
    }

    /// Every entry must have succeeded, in order, with an update exactly when the step
    /// was a decision; returns the rewards.
    fn check(
        &self,
        reply: &pb::StepBatchResponse,
        j: u64,
        decision: bool,
        subgoals: usize,
    ) -> anyhow::Result<u64> {
        anyhow::ensure!(
            reply.results.len() == self.episodes.len(),
            "step {j}: {} results for {} entries",
            reply.results.len(),
            self.episodes.len()
        );
        let mut rewards = 0;
        for (result, id) in reply.results.iter().zip(&self.episodes) {
            anyhow::ensure!(result.episode_id == *id, "step {j}: results out of order");
            if let Some(error) = &result.error {
                anyhow::bail!("step {j}, episode {id}: {} ({})", error.message, error.kind);
            }
            match (&result.update, decision) {
                (Some(update), true) => {
                    anyhow::ensure!(
                        update.frame_index == j
                            && update.h_hat.len() == subgoals
                            && update.h_hat.iter().all(|h| (0.0..=1.0).contains(h)),
                        "step {j}, episode {id}: bad update {update:?}"
                    );
                    rewards += 1;
                }
                (None, false) => {}
                (Some(_), false) => anyhow::bail!("step {j}: a reward for a non-decision frame"),
                (None, true) => anyhow::bail!("step {j}, episode {id}: no reward for a decision"),
            }
        }
        Ok(rewards)
    }
}

async fn next_reply(
    replies: &mut Streaming<pb::StepBatchResponse>,
) -> anyhow::Result<pb::StepBatchResponse> {
    replies
        .message()
        .await
        .map_err(status_error)?
        .context("the server ended the stream before answering every step")
}

fn status_error(status: tonic::Status) -> anyhow::Error {
    anyhow::anyhow!("{:?}: {}", status.code(), status.message())
}
