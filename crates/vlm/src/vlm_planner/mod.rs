//! The paper's setup (Section 3.1, appendix prompts) against a VLM backend. The
//! pipeline ([`crate::pipeline`]) runs it; this planner provides its stages:
//! - [`stages`]: objects (a chain-of-thought caption, then the task-relevant objects),
//!   subgoals, the initial status (yes/no per subgoal, or batched);
//! - [`affordances`]: the programs (satisfied, then unsatisfied showing it), each
//!   compiled, compile errors sent back as repair prompts;
//! - [`recheck`]: the Set-of-Mark question for missed objects;
//! - [`asking`]: one query counted and measured, unreadable answers asked again;
//! - [`text`]: reading names, labels and code out of answers.

mod affordances;
mod asking;
mod recheck;
mod stages;
mod text;

use std::sync::Arc;

use futures::FutureExt as _;
use futures::future::BoxFuture;

use crate::backend::VlmBackend;
use crate::config::{VlmConfig, VqaMode};
use crate::error::SetupError;
use crate::pipeline::{PlanCache, SetupPipeline};
use crate::planner::{RecheckOutcome, RecheckRequest, SetupOutcome, SetupPlanner, SetupRequest};
use crate::prompts::PromptSet;
use crate::setup_cache::SetupCache;
use stages::VlmStages;

/// Pipeline settings beyond the backend.
#[derive(Debug, Clone, Copy)]
pub struct PipelineOptions {
    /// Initial status per subgoal or batched.
    pub vqa_mode: VqaMode,
    /// Repair prompts per affordance function after a compile error.
    pub repair_attempts: u32,
    /// Re-asks after an unreadable answer.
    pub answer_retries: u32,
    /// Plans kept in the setup cache.
    pub cache_capacity: u64,
}

impl PipelineOptions {
    /// The options of a [`VlmConfig`].
    pub fn from_config(config: &VlmConfig) -> Self {
        Self {
            vqa_mode: config.vqa_mode,
            repair_attempts: config.repair_attempts,
            answer_retries: config.answer_retries,
            cache_capacity: config.cache_capacity,
        }
    }
}

impl Default for PipelineOptions {
    fn default() -> Self {
        Self::from_config(&VlmConfig::default())
    }
}

/// The setup pipeline over one VLM backend, with its setup cache.
#[derive(Debug)]
pub struct VlmPlanner {
    pipeline: SetupPipeline<VlmStages>,
    cache: Arc<SetupCache>,
}

impl VlmPlanner {
    /// A planner asking `backend`, with `prompts`.
    pub fn new(backend: Arc<dyn VlmBackend>, prompts: PromptSet, options: PipelineOptions) -> Self {
        let cache = Arc::new(SetupCache::new(options.cache_capacity));
        let plan_cache = PlanCache::new(Arc::clone(&cache), prompts.version().clone());
        let stages = VlmStages {
            backend,
            prompts,
            options,
        };
        Self {
            pipeline: SetupPipeline::new(stages, Some(plan_cache)),
            cache,
        }
    }

    /// The setup cache (hit and miss counts).
    pub fn cache(&self) -> &SetupCache {
        &self.cache
    }

    /// The prompt templates in use.
    pub fn prompts(&self) -> &PromptSet {
        &self.pipeline.stages().prompts
    }
}

impl SetupPlanner for VlmPlanner {
    fn backend(&self) -> &str {
        self.pipeline.stages().backend.name()
    }

    fn model(&self) -> &str {
        self.pipeline.stages().backend.model()
    }

    fn plan<'a>(
        &'a self,
        request: &'a SetupRequest,
    ) -> BoxFuture<'a, Result<SetupOutcome, SetupError>> {
        self.pipeline.plan(request).boxed()
    }

    fn recheck<'a>(
        &'a self,
        request: &'a RecheckRequest,
    ) -> BoxFuture<'a, Result<RecheckOutcome, SetupError>> {
        self.pipeline.recheck(request).boxed()
    }
}
