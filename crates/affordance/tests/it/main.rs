//! The integration tests of t2reward-affordance as one binary, a module per behaviour.
//! The no-allocation test is its own binary without libtest's harness (see
//! Cargo.toml); both share `tests/common`.

#![allow(clippy::expect_used, clippy::panic, clippy::unwrap_used)]

#[path = "../common/mod.rs"]
mod common;

mod demo_relations;
mod error_messages;
mod functions;
mod hostile_inputs;
mod never_panics;
mod reference_doc;
mod worst_case_cost;
