//! One episode's frame stream: frames out on a bidirectional stream, every reward back
//! checked against the frame it answers, and the frame-to-reward latency recorded.

use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Duration;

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

use crate::codec::EncodedFrameCodec;
use crate::frame_encoder::FrameEncoder;
use crate::latency::LatencyRecorder;
use crate::pacing::{Pacing, StartGate};

const STREAM_FRAMES: &str = "/t2reward.v1.RewardService/StreamFrames";

/// What every episode's stream shares.
#[derive(Debug)]
pub struct StreamShared {
    pub encoder: FrameEncoder,
    /// Frames per episode.
    pub frames: u64,
    pub decision_every: u64,
    /// Decision frames in flight per episode.
    pub window: usize,
    pub subgoals: usize,
    /// After the start, no frame is sent once this has passed.
    pub duration: Duration,
    /// Where the streams wait for each other once set up; their schedules start there.
    pub gate: StartGate,
    /// Frame-to-reward latency of every decision frame but the first.
    pub latency: LatencyRecorder,
    /// From starting the call to the first frame's reward (stream set-up included).
    pub first_reward: LatencyRecorder,
}

impl StreamShared {
    /// Whether frame `j` (1-based) asks for a reward: every `decision_every`-th, the
    /// first (which times the stream's set-up) and the last.
    pub fn is_decision(&self, j: u64) -> bool {
        j == 1 || j == self.frames || j.is_multiple_of(self.decision_every)
    }
}

/// Counts of one finished stream.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StreamOutcome {
    /// Every frame, the first included.
    pub frames_sent: u64,
    /// Frames sent after the start: the measured ones.
    pub measured_frames: u64,
    pub rewards: u64,
}

/// A decision frame waiting for its reward.
#[derive(Debug, Clone, Copy)]
struct Pending {
    index: u64,
    /// Where its latency counts from: when it was sent (max rate), or when it was due
    /// and the client woke for it (fixed rate), before waiting for the window.
    since: Instant,
}

/// A stream whose first frame has been answered.
#[derive(Debug)]
struct OpenStream {
    tx: mpsc::Sender<Bytes>,
    replies: Streaming<pb::RewardUpdate>,
}

/// Streams one open episode's frames.
#[derive(Debug)]
pub struct EpisodeStream {
    pub channel: Channel,
    pub episode_id: String,
    /// The episode's position among all, for the latency shard.
    pub ordinal: usize,
    pub pacing: Pacing,
}

impl EpisodeStream {
    /// Sets the stream up with the first frame, passes the start gate (also after a
    /// failed set-up, so the other streams are not kept waiting), then streams the rest.
    pub async fn run(self, shared: Arc<StreamShared>) -> anyhow::Result<StreamOutcome> {
        let set_up = self.set_up(&shared).await;
        let start = shared.gate.pass().await;
        let id = self.episode_id.clone();
        let stream = set_up.with_context(|| format!("episode {id}: setting up the stream"))?;
        self.stream(stream, start, &shared)
            .await
            .with_context(|| format!("episode {id}"))
    }

    /// Starts the call with frame 1 and waits for its reward.
    async fn set_up(&self, shared: &StreamShared) -> anyhow::Result<OpenStream> {
        // The first frame is queued before the call starts: a server may send its
        // response headers only with the first reply.
        let (tx, rx) = mpsc::channel(shared.window + 1);
        let started = Instant::now();
        tx.send(shared.encoder.message(1, true, Some(&self.episode_id)))
            .await
            .context("queueing the first frame")?;
        let mut grpc = tonic::client::Grpc::new(self.channel.clone());
        grpc.ready().await.context("connection not ready")?;
        let response = grpc
            .streaming(
                Request::new(ReceiverStream::new(rx)),
                PathAndQuery::from_static(STREAM_FRAMES),
                EncodedFrameCodec::default(),
            )
            .await
            .map_err(status_error)?;
        let mut replies = response.into_inner();
        let first = next_reply(&mut replies).await?;
        check_reply(&first, 1, shared.subgoals)?;
        shared.first_reward.record(self.ordinal, started.elapsed());
        Ok(OpenStream { tx, replies })
    }

    /// Frames 2 and on, paced from `start`, then the half-close and the last rewards.
    async fn stream(
        self,
        open: OpenStream,
        start: Instant,
        shared: &StreamShared,
    ) -> anyhow::Result<StreamOutcome> {
        let OpenStream { tx, mut replies } = open;
        let mut outcome = StreamOutcome {
            frames_sent: 1,
            measured_frames: 0,
            rewards: 1,
        };
        let stop_sending_at = start + shared.duration;
        let mut pending: VecDeque<Pending> = VecDeque::with_capacity(shared.window + 1);
        for j in 2..=shared.frames {
            if Instant::now() >= stop_sending_at {
                break;
            }
            let due = self.pacing.due(start, j);
            // Fixed rate: latency counts from when the client wakes for the due frame,
            // so waiting for the in-flight window counts (a server behind schedule
            // shows) but tokio's timer waking up to a millisecond after the due time,
            // the client's own lateness, does not.
            let mut since = None;
            if let Some(due) = due {
                // Take replies while waiting, so their latencies are read on time.
                while !pending.is_empty() {
                    tokio::select! {
                        biased;
                        reply = next_reply(&mut replies) => {
                            self.accept(reply?, &mut pending, shared)?;
                            outcome.rewards += 1;
                        }
                        () = sleep_until(due) => break,
                    }
                }
                sleep_until(due).await;
                since = Some(Instant::now());
            } else if j == 2 {
                sleep_until(start).await;
            }
            while pending.len() >= shared.window {
                let reply = next_reply(&mut replies).await?;
                self.accept(reply, &mut pending, shared)?;
                outcome.rewards += 1;
            }
            let decision = shared.is_decision(j);
            let since = since.unwrap_or_else(Instant::now);
            tx.send(shared.encoder.message(j, decision, None))
                .await
                .map_err(|_| anyhow::anyhow!("the server ended the stream at frame {j}"))?;
            outcome.frames_sent += 1;
            outcome.measured_frames += 1;
            if decision {
                pending.push_back(Pending { index: j, since });
            }
        }
        // Half-close: the server answers what is left and ends the stream once it has
        // applied every frame.
        drop(tx);
        while let Some(reply) = replies.message().await.map_err(status_error)? {
            self.accept(reply, &mut pending, shared)?;
            outcome.rewards += 1;
        }
        anyhow::ensure!(
            pending.is_empty(),
            "the stream ended with {} rewards outstanding (next: frame {})",
            pending.len(),
            pending.front().map_or(0, |p| p.index)
        );
        Ok(outcome)
    }

    fn accept(
        &self,
        reply: pb::RewardUpdate,
        pending: &mut VecDeque<Pending>,
        shared: &StreamShared,
    ) -> anyhow::Result<()> {
        let expected = pending.pop_front().with_context(|| {
            format!(
                "a reward for frame {}, which was not a decision",
                reply.frame_index
            )
        })?;
        check_reply(&reply, expected.index, shared.subgoals)?;
        shared
            .latency
            .record(self.ordinal, expected.since.elapsed());
        Ok(())
    }
}

async fn next_reply(replies: &mut Streaming<pb::RewardUpdate>) -> anyhow::Result<pb::RewardUpdate> {
    replies
        .message()
        .await
        .map_err(status_error)?
        .context("the server ended the stream before answering every decision frame")
}

/// A reward must answer the expected frame with one h_hat in [0, 1] per subgoal.
fn check_reply(reply: &pb::RewardUpdate, index: u64, subgoals: usize) -> anyhow::Result<()> {
    anyhow::ensure!(
        reply.frame_index == index,
        "reward for frame {}, expected frame {index}",
        reply.frame_index
    );
    anyhow::ensure!(
        reply.h_hat.len() == subgoals && reply.h_hat.iter().all(|h| (0.0..=1.0).contains(h)),
        "frame {index}: h_hat {:?} is not {subgoals} values in [0, 1]",
        reply.h_hat
    );
    Ok(())
}

fn status_error(status: tonic::Status) -> anyhow::Error {
    anyhow::anyhow!("{:?}: {}", status.code(), status.message())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replies_must_answer_the_expected_frame_with_n_values() {
        let reply = |frame_index, h_hat: Vec<f64>| pb::RewardUpdate {
            frame_index,
            h_hat,
            ..pb::RewardUpdate::default()
        };
        assert!(check_reply(&reply(3, vec![0.2, 1.0]), 3, 2).is_ok());
        assert!(check_reply(&reply(4, vec![0.2, 1.0]), 3, 2).is_err());
        assert!(check_reply(&reply(3, vec![0.2]), 3, 2).is_err());
        assert!(check_reply(&reply(3, vec![0.2, 1.5]), 3, 2).is_err());
    }
}
