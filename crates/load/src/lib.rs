//! `t2reward-load`: a load generator for the t2reward service, or for anything that
//! serves the same `t2reward.v1.RewardService` calls (OpenEpisode with a client-given
//! plan, StreamFrames, CloseEpisode).
//!
//! A run ([`load_run::run`]) opens E episodes of a synthetic tabletop
//! ([`scene::TabletopScene`]: N cubes lowered into their bowls and lifted out, the
//! *inside* relation per subgoal, no VLM and no image), streams each episode's frames
//! on its own bidirectional stream ([`episode_stream::EpisodeStream`]) at a fixed total
//! rate or as fast as rewards come back ([`pacing::Pacing`]), closes the episodes and
//! reports ([`report::LoadReport`]): frames per second, frame-to-reward latency
//! percentiles (HdrHistogram, [`latency`]), OpenEpisode time, and, given the server's
//! pid, its resident memory per open episode ([`process_memory`]). Frames go out as
//! bytes encoded once per scene step ([`frame_encoder`], [`codec`]), so that the client
//! takes as little of the machine from the server as it can.
//!
//! With `--batch B` the episodes are stepped B at a time by vectorised actors
//! ([`batch_actor::BatchActor`]), one StepBatch stream each, one message per vector
//! step with every detection naming its object by index. With `--metrics-addr` the
//! server's own histogram of frame latency is read before and after the run
//! ([`server_latency`]).
//!
//! Next to the streams, a plain thread measures how late the machine wakes a 1 ms
//! sleep ([`stall_probe`]): latency percentiles cannot beat the machine's own stalls.
//! With `--noisy-neighbour`, one episode at the largest allowed per-frame cost is
//! pushed flat out beside them while health is timed ([`noisy_neighbour`]).
//!
//! Every run is bounded: a frame count, a `--duration` after which no frame is sent,
//! and a grace period after which the run gives up. It talks to loopback addresses
//! only ([`loopback`]).

#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

pub mod args;
pub mod batch_actor;
pub mod codec;
pub mod episode_stream;
pub mod frame_encoder;
pub mod latency;
pub mod load_run;
pub mod loopback;
pub mod noisy_neighbour;
pub mod pacing;
pub mod process_memory;
pub mod report;
pub mod scene;
pub mod server_latency;
pub mod stall_probe;

pub use args::{LoadArgs, Rate};
pub use load_run::run;
pub use report::LoadReport;
