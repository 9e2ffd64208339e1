//! The integration tests of t2reward-filter as one binary, a module per behaviour.
//! The no-allocation test is its own binary without libtest's harness (see
//! Cargo.toml).

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod behaviour;
mod decision_step;
mod paper_golden;
mod properties;
