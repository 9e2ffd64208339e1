//! What a planner provides to the setup pipeline: one answer per stage. Overrides,
//! checks, the cache, reports, deadlines and metrics are the pipeline's, so a planner
//! only says how it finds objects, subgoals, h0 and programs, and what a re-check missed.

use std::future::Future;

use t2reward_affordance::{Detection, ImageSize, LabelTable};

use crate::error::SetupError;
use crate::plan::{PlanLimits, SubgoalSpec};
use crate::planner::RecheckRequest;
use crate::query::PromptImage;
use crate::report::StageSource;
use crate::stage_run::StageRun;

/// What the stages see of the episode.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StageInput<'a> {
    /// The task in natural language.
    pub(crate) task: &'a str,
    /// The image the stage asks about, when there is one.
    pub(crate) image: Option<&'a PromptImage>,
    /// The image size programs are compiled for.
    pub(crate) image_size: ImageSize,
    /// The boxes known: the initial detections, or the tracked boxes of a re-check.
    pub(crate) detections: &'a [Detection],
    /// Bounds the plan must keep.
    pub(crate) limits: &'a PlanLimits,
}

/// The subgoals a stage planned, with the programs it wrote along with them (the rules
/// planner's relation templates), one per subgoal.
#[derive(Debug, Clone)]
pub(crate) struct DraftSubgoals {
    pub(crate) specs: Vec<SubgoalSpec>,
    pub(crate) programs: Option<Vec<String>>,
}

impl DraftSubgoals {
    /// Subgoals without programs.
    pub(crate) fn specs(specs: Vec<SubgoalSpec>) -> Self {
        Self {
            specs,
            programs: None,
        }
    }
}

/// What a re-check found.
#[derive(Debug, Clone)]
pub(crate) struct MissedObjects {
    /// Object labels the plan lacks, in the order found; empty when nothing was missed.
    pub(crate) added: Vec<String>,
    /// The image the revised subgoals are asked on (the frame with its marks drawn),
    /// when it is not the re-check's own image.
    pub(crate) marked: Option<PromptImage>,
}

/// The subgoals stage 3 or 4 answers for, and what it needs about them.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SubgoalInput<'a> {
    pub(crate) input: StageInput<'a>,
    /// The plan's labels.
    pub(crate) labels: &'a LabelTable,
    /// The subgoals to answer for.
    pub(crate) specs: &'a [SubgoalSpec],
    /// Programs the subgoal stage wrote for them, if it did (one per subgoal).
    pub(crate) drafts: Option<&'a [String]>,
    /// Their accepted programs, given to stage 3 when
    /// [`PlanStages::STATUS_READS_PROGRAMS`] (one per subgoal).
    pub(crate) programs: Option<&'a [String]>,
}

/// The stages of one planner. Every method answers its stage only; a stage that
/// queries counts its queries and warnings on `run`.
pub(crate) trait PlanStages: Send + Sync {
    /// How the report names the stages these methods answered.
    const SOURCE: StageSource;
    /// Whether the initial status is read from the affordance programs, so that stage
    /// runs after the programs instead of beside them.
    const STATUS_READS_PROGRAMS: bool;

    /// The backend name reports and metrics give.
    fn backend(&self) -> &str;

    /// The model that answers.
    fn model(&self) -> &str;

    /// Stage 1: the task-relevant object labels.
    fn objects(&self, run: &StageRun, input: &StageInput<'_>) -> impl Answer<Vec<String>>;

    /// Stage 2: subgoals over `objects`.
    fn subgoals(
        &self,
        run: &StageRun,
        input: &StageInput<'_>,
        objects: &[String],
    ) -> impl Answer<DraftSubgoals>;

    /// Stage 3: h0 per subgoal.
    fn initial_status(&self, run: &StageRun, at: &SubgoalInput<'_>) -> impl Answer<Vec<bool>>;

    /// Stage 4: one compiled program per subgoal.
    fn affordances(&self, run: &StageRun, at: &SubgoalInput<'_>) -> impl Answer<Vec<String>>;

    /// The re-check: objects the plan lacks.
    fn missed_objects(&self, run: &StageRun, at: &RecheckRequest) -> impl Answer<MissedObjects>;
}

/// A stage's answer, to come.
pub(crate) trait Answer<T>: Future<Output = Result<T, SetupError>> + Send {}

impl<T, F: Future<Output = Result<T, SetupError>> + Send> Answer<T> for F {}
