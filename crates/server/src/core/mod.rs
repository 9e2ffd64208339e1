//! The domain core of the service: open episodes and their per-frame path, the trace,
//! the registry (which alone decides whether an episode is alive) and the errors.
//!
//! It speaks no protobuf and knows no transport: it takes checked frames and returns
//! decisions; `grpc` converts both ways and maps errors to statuses.

pub mod episode;
pub mod error;
pub mod frame;
pub mod registry;
pub mod trace;
