//! The integration tests of t2reward-load as one binary, a module per behaviour.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod against_server;
