//! `t2reward relabel`: rewards for recorded trajectories, in-process, with no gRPC.
//!
//! The input is JSON Lines, one episode per line ([`format`]): the task, the plan or
//! the initial detections a planner makes one from, the filter settings and the
//! frames of detections. Each episode goes through the same checks, setup and filter
//! as OpenEpisode and StreamFrames ([`episode_run`]), and its line of output carries
//! h_hat after every frame and the reward of every decision frame. Episodes run in
//! parallel over the cores and are written in input order as they finish, each line
//! flushed, so a run that stops loses nothing written and `--resume` carries on after
//! the last complete line ([`output`]).

pub mod episode_run;
pub mod format;
pub mod output;
pub mod run;

pub use run::{RelabelArgs, relabel};
