//! OpenEpisode's work: check the request, run the planner (VLM stages or the rules
//! planner, skipping what the client overrides) within the call's deadline, and build
//! the episode from the plan.

use std::time::Duration;

use t2reward_affordance::{Detection, ImageSize};
use t2reward_proto::v1 as pb;
use t2reward_vlm::planner::{SetupPlanner, SetupRequest};
use t2reward_vlm::query::PromptImage;
use t2reward_vlm::report::SetupReport;
use tokio::time::Instant;

use crate::config::FilterDefaults;
use crate::convert;
use t2reward_vlm::error::SetupError;
use t2reward_vlm::plan::Plan;
use t2reward_vlm::stage::Stage;

use crate::episode::{Episode, EpisodeInit, FrameLimits};
use crate::error::ServiceError;
use crate::limits::Limits;

/// When the setup must be done: the call's `grpc-timeout` if it has one (at most
/// `default`), else `default`, from now, less [`reply_margin`]. The transport cancels a
/// call whose `grpc-timeout` has passed (CANCELLED, "Timeout expired"), so the setup
/// must end a little earlier for its own DEADLINE_EXCEEDED, which names the stage, to
/// reach the client.
pub fn deadline<T>(request: &tonic::Request<T>, default: Duration) -> Instant {
    let budget = request
        .metadata()
        .get("grpc-timeout")
        .and_then(|value| value.to_str().ok())
        .and_then(parse_grpc_timeout)
        .map_or(default, |timeout| timeout.min(default));
    Instant::now() + budget.saturating_sub(reply_margin(budget))
}

/// The part of a call's time budget kept for sending the answer: a tenth, at most
/// 250 ms.
pub fn reply_margin(budget: Duration) -> Duration {
    (budget / 10).min(Duration::from_millis(250))
}

/// Parses the gRPC wire form of a timeout: up to 8 digits and a unit (H M S m u n).
fn parse_grpc_timeout(text: &str) -> Option<Duration> {
    let (digits, unit) = text.split_at(text.len().checked_sub(1)?);
    if digits.is_empty() || digits.len() > 8 {
        return None;
    }
    let value: u64 = digits.parse().ok()?;
    Some(match unit {
        "H" => Duration::from_secs(value.saturating_mul(3600)),
        "M" => Duration::from_secs(value.saturating_mul(60)),
        "S" => Duration::from_secs(value),
        "m" => Duration::from_millis(value),
        "u" => Duration::from_micros(value),
        "n" => Duration::from_nanos(value),
        _ => return None,
    })
}

/// Runs the setup for `request` and builds its episode.
pub async fn open_episode(
    planner: &dyn SetupPlanner,
    request: pb::OpenEpisodeRequest,
    limits: &Limits,
    filter_defaults: &FilterDefaults,
    deadline: Instant,
) -> Result<(Episode, SetupReport), ServiceError> {
    let task = request.task.trim().to_owned();
    if task.is_empty() {
        return Err(ServiceError::invalid(
            "task",
            "must not be empty: say what the robot should do",
        ));
    }
    Limits::bytes("task", &task, limits.max_task_bytes)?;
    check_request_labels(&request, limits)?;
    check_overrides(request.plan.as_ref(), limits)?;
    let (image, image_size) = image_of(&request, limits)?;
    let (filter, trace_length) = convert::filter_config(request.filter.as_ref(), filter_defaults)?;
    Limits::count(
        "initial_detections",
        request.initial_detections.len(),
        limits.max_detections_per_frame,
    )?;
    let mut initial_detections = Vec::with_capacity(request.initial_detections.len());
    for (i, d) in request.initial_detections.iter().enumerate() {
        let (rect, score) = convert::detection(d, image_size, limits.max_label_bytes).map_err(
            |(sub, message)| {
                ServiceError::invalid(format!("initial_detections[{i}]{sub}"), message)
            },
        )?;
        initial_detections.push(Detection::new(d.label.clone(), rect, score));
    }
    let setup = SetupRequest {
        task: task.clone(),
        image,
        image_size,
        initial_detections,
        overrides: convert::plan_overrides(request.plan.as_ref()),
        limits: limits.plan_limits(),
        deadline,
    };
    let started = Instant::now();
    let outcome = planner.plan(&setup).await.map_err(ServiceError::Setup)?;
    tracing::debug!(seconds = started.elapsed().as_secs_f64(), "setup finished");
    check_plan(&outcome.plan, limits)?;
    let episode = Episode::new(EpisodeInit {
        task,
        labels: request.labels,
        image: image_size,
        plan: outcome.plan,
        filter,
        trace_length,
        initial_detections: request.initial_detections,
        limits: FrameLimits {
            max_detections: limits.max_detections_per_frame,
            max_label_bytes: limits.max_label_bytes,
        },
    })?;
    Ok((episode, outcome.report))
}

fn check_request_labels(
    request: &pb::OpenEpisodeRequest,
    limits: &Limits,
) -> Result<(), ServiceError> {
    Limits::count("labels", request.labels.len(), limits.max_request_labels)?;
    for (key, value) in &request.labels {
        Limits::bytes(
            &format!("labels[{key:?}]"),
            key,
            limits.max_request_label_bytes,
        )?;
        Limits::bytes(
            &format!("labels[{key:?}]"),
            value,
            limits.max_request_label_bytes,
        )?;
    }
    Ok(())
}

/// Bounds on what the client supplies, before any stage runs on it.
fn check_overrides(
    overrides: Option<&pb::PlanOverrides>,
    limits: &Limits,
) -> Result<(), ServiceError> {
    let Some(o) = overrides else {
        return Ok(());
    };
    Limits::count("plan.objects", o.objects.len(), limits.max_objects)?;
    for (i, label) in o.objects.iter().enumerate() {
        Limits::bytes(&format!("plan.objects[{i}]"), label, limits.max_label_bytes)?;
    }
    Limits::count("plan.subgoals", o.subgoals.len(), limits.max_subgoals)?;
    Limits::count(
        "plan.initial_status",
        o.initial_status.len(),
        limits.max_subgoals,
    )?;
    Limits::count("plan.affordances", o.affordances.len(), limits.max_subgoals)?;
    for (i, source) in o.affordances.iter().enumerate() {
        Limits::bytes(
            &format!("plan.affordances[{i}]"),
            source,
            limits.max_affordance_bytes,
        )?;
    }
    Ok(())
}

/// Bounds on the plan whoever made it (a VLM's answer is as untrusted as a client's).
fn check_plan(plan: &Plan, limits: &Limits) -> Result<(), ServiceError> {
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

/// The first frame (decoded far enough to know its size), or the size the client gives
/// when it sends no image.
fn image_of(
    request: &pb::OpenEpisodeRequest,
    limits: &Limits,
) -> Result<(Option<PromptImage>, ImageSize), ServiceError> {
    if request.image.is_empty() {
        let size = request
            .image_size
            .as_ref()
            .map(|s| ImageSize::new(s.width, s.height));
        return match size {
            Some(size) if size.is_valid() => Ok((None, size)),
            _ => Err(ServiceError::invalid(
                "image",
                "send the first frame (PNG or JPEG), or image_size when every setup stage is overridden",
            )),
        };
    }
    if request.image.len() > limits.max_image_bytes {
        return Err(ServiceError::invalid(
            "image",
            format!(
                "is {} bytes, at most {} allowed",
                request.image.len(),
                limits.max_image_bytes
            ),
        ));
    }
    let image = PromptImage::from_encoded(request.image.clone())
        .map_err(|e| ServiceError::invalid("image", e.to_string()))?;
    let (width, height) = image.dimensions();
    let size = ImageSize::new(width, height);
    let pixels = u64::from(width) * u64::from(height);
    if pixels > limits.max_image_pixels {
        return Err(ServiceError::invalid(
            "image",
            format!(
                "is {width}x{height} = {pixels} pixels, at most {} allowed",
                limits.max_image_pixels
            ),
        ));
    }
    if !size.is_valid() {
        return Err(ServiceError::invalid(
            "image",
            format!("has no pixels ({width}x{height})"),
        ));
    }
    Ok((Some(image), size))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grpc_timeouts_parse_in_every_unit() {
        assert_eq!(parse_grpc_timeout("2S"), Some(Duration::from_secs(2)));
        assert_eq!(
            parse_grpc_timeout("1500m"),
            Some(Duration::from_millis(1500))
        );
        assert_eq!(parse_grpc_timeout("3M"), Some(Duration::from_secs(180)));
        assert_eq!(parse_grpc_timeout("1H"), Some(Duration::from_secs(3600)));
        assert_eq!(parse_grpc_timeout("7u"), Some(Duration::from_micros(7)));
        assert_eq!(parse_grpc_timeout("9n"), Some(Duration::from_nanos(9)));
        for bad in ["", "S", "12", "123456789S", "5x", "-1S"] {
            assert_eq!(parse_grpc_timeout(bad), None, "{bad:?}");
        }
    }

    #[test]
    fn the_setup_ends_before_the_call_does() {
        assert_eq!(
            reply_margin(Duration::from_millis(1500)),
            Duration::from_millis(150)
        );
        assert_eq!(
            reply_margin(Duration::from_secs(300)),
            Duration::from_millis(250)
        );
        let mut request = tonic::Request::new(());
        request.set_timeout(Duration::from_secs(2));
        let before = Instant::now();
        let deadline = deadline(&request, Duration::from_secs(300));
        assert!(deadline <= Instant::now() + Duration::from_millis(1800));
        assert!(deadline >= before + Duration::from_millis(1800));
    }
}
