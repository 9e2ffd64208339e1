//! OpenEpisode's work: check the request (all of it that does not need the plan), run
//! the planner (VLM stages or the rules planner, skipping what the client overrides)
//! within the call's deadline, and build the episode from the plan.

use t2reward_proto::v1 as pb;
use t2reward_vlm::error::SetupError;
use t2reward_vlm::plan::Plan;
use t2reward_vlm::planner::{SetupPlanner, SetupRequest};
use t2reward_vlm::report::SetupReport;
use t2reward_vlm::stage::Stage;
use tokio::time::Instant;

use crate::config::FilterDefaults;
use crate::core::episode::{Episode, EpisodeInit};
use crate::core::error::ServiceError;
use crate::core::frame::CheckedDetection;
use crate::grpc::validate;
use crate::limits::RequestLimits;

/// Checks `request`, runs the setup for it and builds its episode.
pub async fn open_episode(
    planner: &dyn SetupPlanner,
    request: pb::OpenEpisodeRequest,
    limits: &RequestLimits,
    filter_defaults: &FilterDefaults,
    deadline: Instant,
) -> Result<(Episode, SetupReport), ServiceError> {
    let checked = validate::open_episode(request, limits, filter_defaults)?;
    let setup = SetupRequest {
        task: checked.task.clone(),
        image: checked.image,
        image_size: checked.image_size,
        initial_detections: checked.initial_detections.clone(),
        overrides: checked.overrides,
        limits: limits.plan_limits(),
        deadline,
    };
    let started = Instant::now();
    let outcome = planner.plan(&setup).await.map_err(ServiceError::Setup)?;
    tracing::debug!(seconds = started.elapsed().as_secs_f64(), "setup finished");
    check_plan(&outcome.plan, limits)?;
    let initial: Vec<CheckedDetection<'_>> = checked
        .initial_detections
        .iter()
        .map(CheckedDetection::from)
        .collect();
    let episode = Episode::new(
        EpisodeInit {
            task: checked.task,
            labels: checked.labels,
            image: checked.image_size,
            plan: outcome.plan,
            filter: checked.filter,
            trace_length: checked.trace_length,
            max_frame_cost: limits.max_frame_cost,
        },
        &initial,
    )?;
    Ok((episode, outcome.report))
}

/// Bounds on the plan whoever made it (a VLM's answer is as untrusted as a client's).
pub(crate) fn check_plan(plan: &Plan, limits: &RequestLimits) -> Result<(), ServiceError> {
    let too_big = |what: String| {
        ServiceError::Setup(SetupError::Unparseable {
            stage: Stage::Subgoals,
            attempts: 1,
            reason: what,
            quote: String::new(),
        })
    };
    if plan.objects.len() > limits.max_objects {
        return Err(too_big(format!(
            "{} objects, at most {}",
            plan.objects.len(),
            limits.max_objects
        )));
    }
    if plan.subgoals.len() > limits.max_subgoals {
        return Err(too_big(format!(
            "{} subgoals, at most {}",
            plan.subgoals.len(),
            limits.max_subgoals
        )));
    }
    if let Some((i, _)) = plan
        .subgoals
        .iter()
        .enumerate()
        .find(|(_, s)| s.affordance.len() > limits.max_affordance_bytes)
    {
        return Err(too_big(format!(
            "the affordance of subgoal {i} is over {} bytes",
            limits.max_affordance_bytes
        )));
    }
    Ok(())
}
