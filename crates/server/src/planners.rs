//! The planners a request may name: the configured backend, and the offline rules
//! planner that every server has whatever is configured.

use std::sync::Arc;

use t2reward_vlm::config::{VlmConfig, VlmConfigError};
use t2reward_vlm::planner::SetupPlanner;

use crate::core::error::{ServiceError, echo};

#[derive(Debug)]
pub struct Planners {
    configured: Arc<dyn SetupPlanner>,
    rules: Arc<dyn SetupPlanner>,
}

impl Planners {
    pub fn new(vlm: &VlmConfig) -> Result<Self, VlmConfigError> {
        Ok(Self {
            configured: vlm.build_planner()?,
            rules: VlmConfig::default().build_planner()?,
        })
    }

    /// The configured planner.
    pub fn configured(&self) -> &Arc<dyn SetupPlanner> {
        &self.configured
    }

    /// The planner `name` picks (empty: the configured one), or INVALID_ARGUMENT at
    /// `field` naming those there are.
    pub fn named(&self, field: &str, name: &str) -> Result<&Arc<dyn SetupPlanner>, ServiceError> {
        if name.is_empty() || name == self.configured.backend() {
            Ok(&self.configured)
        } else if name == self.rules.backend() {
            Ok(&self.rules)
        } else {
            let (configured, rules) = (self.configured.backend(), self.rules.backend());
            let offered = if configured == rules {
                format!("{configured:?}")
            } else {
                format!("{configured:?} and {rules:?}")
            };
            Err(ServiceError::invalid(
                field,
                format!("unknown backend {}; this server has {offered}", echo(name)),
            ))
        }
    }
}
