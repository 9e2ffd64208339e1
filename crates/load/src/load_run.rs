//! One load run: connect, open E episodes, stream them all, close them, report.

use std::sync::Arc;
use std::time::Duration;

use anyhow::Context;
use futures::{StreamExt as _, TryStreamExt as _};
use t2reward_proto::v1 as pb;
use t2reward_proto::v1::reward_service_client::RewardServiceClient;
use tokio::sync::Semaphore;
use tokio::time::Instant;
use tonic::transport::{Channel, Endpoint};

use crate::args::{LoadArgs, Rate};
use crate::batch_actor::BatchActor;
use crate::episode_stream::{EpisodeStream, StreamOutcome, StreamShared};
use crate::frame_encoder::FrameEncoder;
use crate::latency::LatencyRecorder;
use crate::loopback::loopback_addr;
use crate::noisy_neighbour::NoisyNeighbour;
use crate::pacing::{Pacing, StartGate};
use crate::process_memory::resident_bytes;
use crate::report::{LoadReport, MemoryReport, RunSettings, SetupSummary};
use crate::scene::TabletopScene;
use crate::server_latency;
use crate::stall_probe::SleepLatenessProbe;

/// How long the streams may take past --duration before the run gives up on them.
const GRACE: Duration = Duration::from_secs(30);
/// Bound on one OpenEpisode or CloseEpisode call.
const CALL_TIMEOUT: Duration = Duration::from_secs(30);
/// Between the last stream set up and the first measured frame.
const START_DELAY: Duration = Duration::from_millis(20);
/// Stream problems reported by message; the rest are counted.
const PROBLEMS_SHOWN: usize = 5;

/// Runs the load `args` describes. Errors that stop the run early (no connection, a
/// failed OpenEpisode) are returned; problems during streaming are listed in the
/// report.
pub async fn run(args: &LoadArgs) -> anyhow::Result<LoadReport> {
    let addr = loopback_addr(&args.addr)?;
    anyhow::ensure!(args.episodes >= 1, "--episodes must be at least 1");
    anyhow::ensure!(args.connections >= 1, "--connections must be at least 1");
    let concurrency = args
        .concurrency
        .unwrap_or(args.episodes)
        .clamp(1, args.episodes);
    if let Rate::PerSecond(_) = args.rate {
        anyhow::ensure!(
            concurrency == args.episodes,
            "a fixed --rate spreads over every episode; leave --concurrency unset"
        );
    }
    if args.batch > 0 {
        anyhow::ensure!(
            args.window == 1,
            "--batch steps in lock-step, one vector step in flight; leave --window at 1"
        );
        anyhow::ensure!(
            concurrency == args.episodes,
            "--batch steps every episode at once; leave --concurrency unset"
        );
    }
    let scene = TabletopScene::new(args.subgoals)?;
    let channels = connect(addr, args.connections).await?;
    let rss = |pid| resident_bytes(pid).context("reading the server's memory");
    let rss_before = args.server_pid.map(rss).transpose()?;

    let open_started = Instant::now();
    let setup_latency = LatencyRecorder::new(8)?;
    let ids = open_episodes(args, &scene, &channels, &setup_latency).await?;
    let setup_seconds = open_started.elapsed().as_secs_f64();
    let rss_after_open = args.server_pid.map(rss).transpose()?;

    let window = args.window as usize;
    // Streams that all run at once wait for each other once set up, so the set-up of
    // the last does not overlap the measured frames of the first.
    let streams = if args.batch > 0 {
        args.episodes.div_ceil(args.batch)
    } else {
        args.episodes
    };
    let all_at_once = (concurrency == args.episodes).then_some(streams);
    let shared = Arc::new(StreamShared {
        encoder: FrameEncoder::new(&scene),
        frames: args.frames_per_episode,
        decision_every: args.decision_every,
        window,
        subgoals: args.subgoals,
        duration: args.duration,
        gate: StartGate::new(all_at_once, START_DELAY),
        latency: LatencyRecorder::new(16)?,
        first_reward: LatencyRecorder::new(8)?,
    });
    let noisy = if args.noisy_neighbour {
        let own = connect(addr, 2).await?;
        Some(NoisyNeighbour::start(own[0].clone(), own[1].clone()).await?)
    } else {
        None
    };
    let path = if args.batch > 0 { "batch" } else { "stream" };
    let histogram_before = match &args.metrics_addr {
        Some(addr) => Some(server_latency::buckets(
            &server_latency::scrape(addr).await?,
            path,
        )),
        None => None,
    };
    let probe = SleepLatenessProbe::start()?;
    let spawned = Instant::now();
    let streamed = if args.batch > 0 {
        let encoder = Arc::new(FrameEncoder::with_label_indices(&scene));
        step_batches(args, &ids, &channels, &shared, &encoder).await?
    } else {
        stream_episodes(args, &ids, &channels, &shared, concurrency).await?
    };
    let sleep_lateness = probe.finish()?;
    let server_latency = match (&args.metrics_addr, histogram_before) {
        (Some(addr), Some(before)) => {
            let after = server_latency::buckets(&server_latency::scrape(addr).await?, path);
            server_latency::between(&before, &after, path)
        }
        _ => None,
    };
    let noisy_neighbour = match noisy {
        Some(noisy) => Some(noisy.finish().await?),
        None => None,
    };
    let start = shared.gate.start().unwrap_or(spawned);
    let streaming_seconds = start.elapsed().as_secs_f64();
    let stream_setup_seconds = start.saturating_duration_since(spawned).as_secs_f64();
    let rss_after_stream = args.server_pid.map(rss).transpose()?;

    let frames_applied = close_episodes(args, &ids, &channels).await?;
    let rss_after_close = args.server_pid.map(rss).transpose()?;

    let mut problems = streamed.problems;
    if frames_applied != streamed.outcome.frames_sent {
        problems.push(format!(
            "the server applied {frames_applied} frames, {} were sent",
            streamed.outcome.frames_sent
        ));
    }
    let e = args.episodes as f64;
    let memory = match (
        args.server_pid,
        rss_before,
        rss_after_open,
        rss_after_stream,
    ) {
        (Some(pid), Some(before), Some(open), Some(streamed)) => Some(MemoryReport {
            server_pid: pid,
            rss_before_bytes: before,
            rss_after_open_bytes: open,
            rss_after_stream_bytes: streamed,
            rss_after_close_bytes: rss_after_close.unwrap_or_default(),
            per_episode_open_bytes: (open as f64 - before as f64) / e,
            per_episode_bytes: (streamed as f64 - before as f64) / e,
        }),
        _ => None,
    };
    let frames_sent = streamed.outcome.frames_sent;
    Ok(LoadReport {
        target: args.target.clone(),
        addr: addr.to_string(),
        settings: RunSettings {
            episodes: args.episodes,
            subgoals: args.subgoals,
            particles: args.particles,
            frames_per_episode: args.frames_per_episode,
            rate: args.rate.to_string(),
            connections: args.connections,
            concurrency,
            window: args.window,
            decision_every: args.decision_every,
            client_threads: args.client_threads,
            trace_length: args.trace_length,
            batch: args.batch,
        },
        frames_sent,
        frames_applied,
        rewards: streamed.outcome.rewards,
        stream_setup_seconds,
        streaming_seconds,
        frames_per_second: streamed.outcome.measured_frames as f64
            / streaming_seconds.max(f64::MIN_POSITIVE),
        latency: shared.latency.summary()?,
        first_reward: shared.first_reward.summary()?,
        sleep_lateness,
        server_latency,
        setup: SetupSummary {
            seconds: setup_seconds,
            episodes_per_second: e / setup_seconds.max(f64::MIN_POSITIVE),
            per_call: setup_latency.summary()?,
        },
        memory,
        noisy_neighbour,
        stopped_by_duration: frames_sent < args.frames_per_episode * args.episodes as u64,
        problems,
    })
}

/// One HTTP/2 connection per channel.
async fn connect(addr: std::net::SocketAddr, connections: usize) -> anyhow::Result<Vec<Channel>> {
    let endpoint = Endpoint::from_shared(format!("http://{addr}"))?
        .tcp_nodelay(true)
        .connect_timeout(Duration::from_secs(5));
    let mut channels = Vec::with_capacity(connections);
    for _ in 0..connections {
        channels.push(
            endpoint
                .connect()
                .await
                .with_context(|| format!("connecting to {addr}"))?,
        );
    }
    Ok(channels)
}

fn channel_of(channels: &[Channel], ordinal: usize) -> Channel {
    channels[ordinal % channels.len()].clone()
}

async fn open_episodes(
    args: &LoadArgs,
    scene: &TabletopScene,
    channels: &[Channel],
    latency: &LatencyRecorder,
) -> anyhow::Result<Vec<String>> {
    futures::stream::iter(0..args.episodes)
        .map(|ordinal| {
            let filter = pb::FilterSettings {
                particles: Some(args.particles),
                seed: Some(args.seed.wrapping_add(ordinal as u64)),
                trace_length: args.trace_length,
                motion: args.motion.proto() as i32,
                ..pb::FilterSettings::default()
            };
            let mut request = tonic::Request::new(scene.open_request(filter));
            request.set_timeout(CALL_TIMEOUT);
            let mut client = RewardServiceClient::new(channel_of(channels, ordinal));
            async move {
                let started = Instant::now();
                let reply = client
                    .open_episode(request)
                    .await
                    .map_err(|s| anyhow::anyhow!("OpenEpisode: {:?}: {}", s.code(), s.message()))?
                    .into_inner();
                latency.record(ordinal, started.elapsed());
                anyhow::ensure!(
                    !reply.episode_id.is_empty(),
                    "OpenEpisode returned no episode id"
                );
                Ok(reply.episode_id)
            }
        })
        .buffered(args.open_concurrency.max(1))
        .try_collect()
        .await
}

/// Every stream's counts added up, and what went wrong.
#[derive(Debug, Default)]
struct Streamed {
    outcome: StreamOutcome,
    problems: Vec<String>,
}

async fn stream_episodes(
    args: &LoadArgs,
    ids: &[String],
    channels: &[Channel],
    shared: &Arc<StreamShared>,
    concurrency: usize,
) -> anyhow::Result<Streamed> {
    let slots = Arc::new(Semaphore::new(concurrency));
    let tasks: Vec<_> = ids
        .iter()
        .enumerate()
        .map(|(ordinal, id)| {
            let pacing = match args.rate {
                Rate::Max => Pacing::Max,
                Rate::PerSecond(rate) => Pacing::fixed(rate, ids.len(), ordinal),
            };
            let stream = EpisodeStream {
                channel: channel_of(channels, ordinal),
                episode_id: id.clone(),
                ordinal,
                pacing,
            };
            let shared = Arc::clone(shared);
            let slots = Arc::clone(&slots);
            tokio::spawn(async move {
                let _slot = slots.acquire_owned().await?;
                stream.run(shared).await
            })
        })
        .collect();
    collect_streams(args, tasks).await
}

/// Waits for every stream task within the run's bound, adding up their counts.
async fn collect_streams(
    args: &LoadArgs,
    tasks: Vec<tokio::task::JoinHandle<anyhow::Result<StreamOutcome>>>,
) -> anyhow::Result<Streamed> {
    let deadline = Instant::now() + CALL_TIMEOUT + args.duration + GRACE;
    let results = tokio::time::timeout_at(deadline, futures::future::join_all(tasks))
        .await
        .map_err(|_| {
            anyhow::anyhow!(
                "the streams did not finish within {CALL_TIMEOUT:?} of set-up, --duration {:?} \
                 and {GRACE:?}",
                args.duration
            )
        })?;
    let mut streamed = Streamed::default();
    let mut failed = 0_usize;
    for result in results {
        match result.context("stream task") {
            Ok(Ok(outcome)) => {
                streamed.outcome.frames_sent += outcome.frames_sent;
                streamed.outcome.measured_frames += outcome.measured_frames;
                streamed.outcome.rewards += outcome.rewards;
            }
            Ok(Err(error)) | Err(error) => {
                failed += 1;
                if streamed.problems.len() < PROBLEMS_SHOWN {
                    streamed.problems.push(format!("{error:#}"));
                }
            }
        }
    }
    if failed > PROBLEMS_SHOWN {
        streamed
            .problems
            .push(format!("{failed} streams failed in all"));
    }
    Ok(streamed)
}

/// Steps the episodes `--batch` at a time, one actor and StepBatch stream per group.
async fn step_batches(
    args: &LoadArgs,
    ids: &[String],
    channels: &[Channel],
    shared: &Arc<StreamShared>,
    encoder: &Arc<FrameEncoder>,
) -> anyhow::Result<Streamed> {
    let groups: Vec<&[String]> = ids.chunks(args.batch).collect();
    let actors = groups.len();
    let tasks: Vec<_> = groups
        .into_iter()
        .enumerate()
        .map(|(ordinal, group)| {
            let pacing = match args.rate {
                Rate::Max => Pacing::Max,
                // Each actor sends a vector step of `batch` frames at a time.
                Rate::PerSecond(rate) => Pacing::fixed(rate / args.batch as f64, actors, ordinal),
            };
            let actor = BatchActor {
                channel: channel_of(channels, ordinal),
                episodes: group.to_vec(),
                ordinal,
                pacing,
                encoder: Arc::clone(encoder),
            };
            tokio::spawn(actor.run(Arc::clone(shared)))
        })
        .collect();
    collect_streams(args, tasks).await
}

/// Closes every episode; returns the frames the server applied, summed.
async fn close_episodes(
    args: &LoadArgs,
    ids: &[String],
    channels: &[Channel],
) -> anyhow::Result<u64> {
    let frames: Vec<u64> = futures::stream::iter(ids.iter().enumerate())
        .map(|(ordinal, id)| {
            let mut request = tonic::Request::new(pb::CloseEpisodeRequest {
                episode_id: id.clone(),
            });
            request.set_timeout(CALL_TIMEOUT);
            let mut client = RewardServiceClient::new(channel_of(channels, ordinal));
            async move {
                let reply = client
                    .close_episode(request)
                    .await
                    .map_err(|s| anyhow::anyhow!("CloseEpisode: {:?}: {}", s.code(), s.message()))?
                    .into_inner();
                Ok::<_, anyhow::Error>(reply.summary.map_or(0, |s| s.frames))
            }
        })
        .buffer_unordered(args.open_concurrency.max(1))
        .try_collect()
        .await?;
    Ok(frames.iter().sum())
}
