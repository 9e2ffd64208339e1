//! One line's episode: parsed, set up and filtered exactly as OpenEpisode and
//! StreamFrames would, h_hat kept after every frame.

use std::time::Duration;

use crate::config::FilterDefaults;
use crate::core::error::ServiceError;
use crate::core::frame::CheckedFrame;
use crate::grpc::{setup, status, validate};
use crate::limits::RequestLimits;
use crate::planners::Planners;
use crate::relabel::format::{
    EpisodeLine, LineError, RelabelledEpisode, RelabelledFrame, RelabelledLine,
};

/// What every episode of a run shares.
#[derive(Debug)]
pub struct RunContext {
    pub planners: Planners,
    pub limits: RequestLimits,
    pub filter_defaults: FilterDefaults,
    /// Bound on one episode's setup (a VLM planner's queries).
    pub setup_timeout: Duration,
    /// An episode whose filter settings give no seed runs with this plus its line number.
    pub base_seed: u64,
}

/// Relabels input line `line` (from 1); a line that cannot be relabelled gives its
/// error instead, with the kind the gRPC API would have given it.
pub async fn relabel_line(context: &RunContext, line: u64, text: &str) -> RelabelledLine {
    let parsed: EpisodeLine = match serde_json::from_str(text) {
        Ok(parsed) => parsed,
        Err(error) => {
            return RelabelledLine {
                line,
                id: None,
                episode: None,
                error: Some(LineError {
                    kind: "unreadable_line".into(),
                    message: error.to_string(),
                }),
            };
        }
    };
    let id = parsed.id.clone();
    match run(context, line, &parsed).await {
        Ok(episode) => RelabelledLine {
            line,
            id,
            episode: Some(episode),
            error: None,
        },
        Err(error) => RelabelledLine {
            line,
            id,
            episode: None,
            error: Some(LineError {
                kind: status::kind(&error).into(),
                message: error.to_string(),
            }),
        },
    }
}

async fn run(
    context: &RunContext,
    line: u64,
    parsed: &EpisodeLine,
) -> Result<RelabelledEpisode, ServiceError> {
    let request = parsed
        .open_request(context.base_seed.wrapping_add(line))
        .map_err(|message| ServiceError::InvalidArgument {
            field: crate::core::error::FieldPath::new("filter"),
            message,
        })?;
    let planner = context.planners.named("planner", &parsed.planner)?;
    let deadline = tokio::time::Instant::now() + context.setup_timeout;
    let (mut episode, _report) = setup::open_episode(
        planner.as_ref(),
        request,
        &context.limits,
        &context.filter_defaults,
        deadline,
    )
    .await?;
    let seed = episode.filter_config().seed;
    let subgoals = episode
        .plan()
        .subgoals
        .iter()
        .map(|s| s.text.clone())
        .collect();
    let initial_h_hat = episode.h_hat().to_vec();
    let mut frames = Vec::with_capacity(parsed.frames.len());
    for frame in &parsed.frames {
        let proto = frame.proto();
        let objects = episode.plan().objects.len();
        let detections =
            validate::frame_detections(&proto, episode.image(), objects, &context.limits)?;
        let checked = CheckedFrame {
            index: proto.index,
            decision: proto.decision,
            detections: &detections,
        };
        let reward = episode.apply(&checked)?.map(|d| d.reward);
        frames.push(RelabelledFrame {
            index: proto.index,
            h_hat: episode.h_hat().to_vec(),
            reward,
        });
    }
    Ok(RelabelledEpisode {
        subgoals,
        seed,
        initial_h_hat,
        frames,
        total_reward: episode.counters().total_reward,
        done: episode.done(),
    })
}
