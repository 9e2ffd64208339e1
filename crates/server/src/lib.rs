//! The t2reward service: the `t2reward.v1.RewardService` gRPC API over an
//! [`core::registry::EpisodeRegistry`] of open episodes, with gRPC health, reflection (v1 and
//! v1alpha) and Prometheus metrics on their own HTTP port.
//!
//! Start one in-process with [`server::BoundServer::bind`] then
//! [`server::BoundServer::start`]; the `t2reward` binary does the same from the
//! command line ([`cli`]), layering its configuration as [`config`] describes.

pub mod core;
pub mod grpc;

pub mod affordance_tool;
pub mod cli;
pub mod config;
pub mod connection_deadlines;
pub mod health;
pub mod limits;
pub mod metrics;
pub mod planners;
pub mod relabel;
pub mod server;
pub mod telemetry;
