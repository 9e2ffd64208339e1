//! The noisy neighbour: beside the measured streams, one episode whose every frame
//! costs about as much as the server's default `limits.max_frame_cost` allows (six
//! copies of the costliest affordance program, K = 3000), pushed in PushFrames batches
//! as fast as they are answered; and a probe timing a health Check every 50 ms on its
//! own connection. Comparing the measured streams' latency with and without it shows
//! whether one costly client slows everyone else down.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use serde::Serialize;
use t2reward_proto::v1 as pb;
use t2reward_proto::v1::reward_service_client::RewardServiceClient;
use tokio::task::JoinHandle;
use tokio::time::Instant;
use tonic::transport::Channel;
use tonic_health::pb::HealthCheckRequest;
use tonic_health::pb::health_client::HealthClient;

use crate::latency::{LatencyRecorder, LatencySummary};

/// The costliest kind of affordance program (the affordance crate's fixture).
const COSTLY_PROGRAM: &str = include_str!("../../affordance/fixtures/costly.py");
/// Copies of it and particles: just under the default per-frame cost limit.
const SUBGOALS: usize = 6;
const PARTICLES: u32 = 3000;
/// Frames per PushFrames call.
const BATCH: u64 = 64;
/// Between two health checks.
const HEALTH_PERIOD: Duration = Duration::from_millis(50);

/// What the neighbour did and how health answered meanwhile.
#[derive(Debug, Clone, Serialize)]
pub struct NoisyReport {
    pub subgoals: usize,
    pub particles: u32,
    /// Frames of the costly episode the server applied during the run.
    pub frames_applied: u64,
    /// Per PushFrames call of `batch` frames.
    pub batch: u64,
    pub batch_latency: LatencySummary,
    /// Health Check round trips during the run.
    pub health: LatencySummary,
    /// Health checks that failed or took over a second.
    pub health_failures: u64,
}

/// The running neighbour and probe.
#[derive(Debug)]
pub struct NoisyNeighbour {
    stop: Arc<AtomicBool>,
    episode_id: String,
    client: RewardServiceClient<Channel>,
    frames: Arc<AtomicU64>,
    batch_latency: Arc<LatencyRecorder>,
    health: Arc<LatencyRecorder>,
    health_failures: Arc<AtomicU64>,
    tasks: Vec<JoinHandle<()>>,
}

/// A 30 px box of `label` with its left edge at `x`.
fn detection(label: &str, x: f32) -> pb::Detection {
    pb::Detection {
        label: label.into(),
        r#box: Some(pb::BoundingBox {
            x1: x,
            y1: 300.0,
            x2: x + 30.0,
            y2: 330.0,
        }),
        score: 0.9,
        label_index: None,
    }
}

/// OpenEpisode of the costly episode.
fn open_request() -> pb::OpenEpisodeRequest {
    pb::OpenEpisodeRequest {
        task: "Put the red cube in the red bowl".into(),
        image_size: Some(pb::ImageSize {
            width: 640,
            height: 480,
        }),
        plan: Some(pb::PlanOverrides {
            objects: vec!["red cube".into(), "red bowl".into()],
            subgoals: (0..SUBGOALS)
                .map(|i| pb::SubgoalSpec {
                    text: format!("Costly relation {i} holds."),
                    target: "red cube".into(),
                    references: vec!["red bowl".into()],
                })
                .collect(),
            initial_status: vec![false; SUBGOALS],
            affordances: vec![COSTLY_PROGRAM.to_owned(); SUBGOALS],
        }),
        filter: Some(pb::FilterSettings {
            particles: Some(PARTICLES),
            seed: Some(1),
            ..pb::FilterSettings::default()
        }),
        initial_detections: vec![detection("red cube", 100.0), detection("red bowl", 400.0)],
        ..pb::OpenEpisodeRequest::default()
    }
}

/// Frame `index`: the cube sweeping across the image.
fn frame(index: u64) -> pb::Frame {
    let x = 20.0 + (index % 500) as f32;
    pb::Frame {
        index,
        detections: vec![detection("red cube", x), detection("red bowl", 400.0)],
        decision: index % 8 == 7,
    }
}

impl NoisyNeighbour {
    /// Opens the costly episode on `channel` and starts pushing; probes health on
    /// `health_channel`.
    pub async fn start(channel: Channel, health_channel: Channel) -> anyhow::Result<Self> {
        let mut client = RewardServiceClient::new(channel);
        let episode_id = client
            .open_episode(open_request())
            .await
            .map_err(|s| {
                anyhow::anyhow!(
                    "OpenEpisode of the noisy neighbour: {:?}: {}",
                    s.code(),
                    s.message()
                )
            })?
            .into_inner()
            .episode_id;
        let stop = Arc::new(AtomicBool::new(false));
        let frames = Arc::new(AtomicU64::new(0));
        let batch_latency = Arc::new(LatencyRecorder::new(1)?);
        let health = Arc::new(LatencyRecorder::new(1)?);
        let health_failures = Arc::new(AtomicU64::new(0));
        let pusher = {
            let (stop, frames, latency) = (
                Arc::clone(&stop),
                Arc::clone(&frames),
                Arc::clone(&batch_latency),
            );
            let (mut client, episode_id) = (client.clone(), episode_id.clone());
            tokio::spawn(async move {
                let mut next = 0u64;
                while !stop.load(Ordering::Relaxed) {
                    let request = pb::PushFramesRequest {
                        episode_id: episode_id.clone(),
                        frames: (next..next + BATCH).map(frame).collect(),
                    };
                    let started = Instant::now();
                    match client.push_frames(request).await {
                        Ok(reply) => {
                            latency.record(0, started.elapsed());
                            frames.store(reply.into_inner().frames_seen, Ordering::Relaxed);
                        }
                        Err(_) => break,
                    }
                    next += BATCH;
                }
            })
        };
        let prober = {
            let (stop, health, failures) = (
                Arc::clone(&stop),
                Arc::clone(&health),
                Arc::clone(&health_failures),
            );
            let mut client = HealthClient::new(health_channel);
            tokio::spawn(async move {
                let mut tick = tokio::time::interval(HEALTH_PERIOD);
                while !stop.load(Ordering::Relaxed) {
                    tick.tick().await;
                    let started = Instant::now();
                    let mut request = tonic::Request::new(HealthCheckRequest {
                        service: String::new(),
                    });
                    request.set_timeout(Duration::from_secs(1));
                    match client.check(request).await {
                        Ok(_) => health.record(0, started.elapsed()),
                        Err(_) => {
                            failures.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                }
            })
        };
        Ok(Self {
            stop,
            episode_id,
            client,
            frames,
            batch_latency,
            health,
            health_failures,
            tasks: vec![pusher, prober],
        })
    }

    /// Stops pushing and probing, closes the episode and reports.
    pub async fn finish(mut self) -> anyhow::Result<NoisyReport> {
        self.stop.store(true, Ordering::Relaxed);
        for task in self.tasks.drain(..) {
            task.await?;
        }
        let _ = self
            .client
            .close_episode(pb::CloseEpisodeRequest {
                episode_id: self.episode_id.clone(),
            })
            .await;
        Ok(NoisyReport {
            subgoals: SUBGOALS,
            particles: PARTICLES,
            frames_applied: self.frames.load(Ordering::Relaxed),
            batch: BATCH,
            batch_latency: self.batch_latency.summary()?,
            health: self.health.summary()?,
            health_failures: self.health_failures.load(Ordering::Relaxed),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_move_the_cube_and_mark_decisions() {
        assert_eq!(frame(3).index, 3);
        assert!(frame(7).decision && !frame(6).decision);
        let x = |f: pb::Frame| f.detections[0].r#box.unwrap().x1;
        assert!(x(frame(1)) > x(frame(0)));
    }
}
