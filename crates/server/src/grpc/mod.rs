//! The gRPC edge of the service: the RewardService handlers (StepBatch's in `batch`), the one validation step
//! per request (before any planning), proto <-> domain conversion, deadlines, bearer
//! authentication and the error -> status table.

pub mod auth;
pub mod batch;
pub mod convert;
pub mod deadline;
pub mod frame_pool;
pub mod rpc_accounting;
pub mod service;
pub mod setup;
pub mod status;
pub mod validate;
