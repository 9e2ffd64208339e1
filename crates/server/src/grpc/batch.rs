//! StepBatch, the path of vectorised actors: one stream per actor process, each
//! message one frame for each of many episodes, each reply their results in order.
//!
//! Entries succeed or fail on their own. An unknown episode, a bad frame or a frame
//! its episode refuses fails its entry with the code and kind the whole call would
//! have had, leaves that episode as it was, and touches neither the other entries nor
//! the stream. Only what concerns the stream itself ends it: an undecodable or
//! oversized message, too many entries, the server stopping.

use std::sync::Arc;
use std::time::Instant;

use t2reward_proto::v1 as pb;
use tokio::sync::mpsc;
use tokio_stream::StreamExt as _;
use tonic::Streaming;

use crate::core::error::{FieldPath, ServiceError};
use crate::grpc::frame_pool::INLINE_COST;
use crate::grpc::service::{AppState, apply_frame, entry_error};
use crate::grpc::{status, validate};
use crate::metrics;

/// Reads batches until the client ends the stream, a stream-level error, or shutdown,
/// answering each with one result per entry.
pub async fn run(
    state: &Arc<AppState>,
    owner: u64,
    inbound: &mut Streaming<pb::StepBatchRequest>,
    tx: &mpsc::Sender<pb::StepBatchResponse>,
) -> Result<(), ServiceError> {
    loop {
        let message = tokio::select! {
            biased;
            () = state.stopping.cancelled() => return Err(ServiceError::Draining),
            message = inbound.next() => message,
        };
        let received = Instant::now();
        let Some(request) = status::stream_message(message)? else {
            return Ok(());
        };
        let frames = request.frames.len();
        validate::count(
            FieldPath::new("frames"),
            frames,
            state.config.limits.max_frames_per_request,
        )?;
        let reply = step_all(state, owner, request.frames).await;
        tokio::select! {
            biased;
            sent = tx.send(reply) => if sent.is_err() {
                // The client stopped listening; its episodes stay open for it.
                return Ok(());
            } else {
                metrics::frame_latency(metrics::FramePath::Batch, frames, received.elapsed());
            },
            () = state.stopping.cancelled() => return Err(ServiceError::Draining),
        }
    }
}

/// Applies every entry in order. Cheap frames run here, and the task yields to the
/// runtime whenever the frames since it last did could have cost more than one inline
/// piece of work, so a long batch holds a thread no longer than one costly frame does.
async fn step_all(
    state: &Arc<AppState>,
    owner: u64,
    frames: Vec<pb::EpisodeFrame>,
) -> pb::StepBatchResponse {
    let mut results = Vec::with_capacity(frames.len());
    let mut since_yield = 0u64;
    for pb::EpisodeFrame { episode_id, frame } in frames {
        let result = match step_one(state, owner, &episode_id, frame).await {
            Ok((update, inline_cost)) => {
                since_yield = since_yield.saturating_add(inline_cost);
                pb::StepResult {
                    episode_id,
                    update,
                    error: None,
                }
            }
            Err(error) => pb::StepResult {
                episode_id,
                update: None,
                error: Some(entry_error(&error)),
            },
        };
        results.push(result);
        if since_yield > INLINE_COST {
            since_yield = 0;
            tokio::task::yield_now().await;
        }
    }
    pb::StepBatchResponse { results }
}

/// One entry: its update when the frame was a decision, and the worst-case cost of the
/// work done on this thread (0 when it ran on the frame pool).
async fn step_one(
    state: &Arc<AppState>,
    owner: u64,
    episode_id: &str,
    frame: Option<pb::Frame>,
) -> Result<(Option<pb::RewardUpdate>, u64), ServiceError> {
    state.ensure_running()?;
    let frame =
        frame.ok_or_else(|| ServiceError::invalid("frame", "each entry must carry a frame"))?;
    let entry = state.episode(episode_id, owner)?;
    let cost = {
        let mut episode = entry.lock();
        let cost = episode.frame_cost().0;
        if cost <= INLINE_COST {
            return Ok((
                apply_frame(&mut episode, &frame, &state.config.limits)?,
                cost,
            ));
        }
        cost
    };
    let shared = Arc::clone(state);
    let update = state
        .frame_pool
        .run(cost, move || {
            apply_frame(&mut entry.lock(), &frame, &shared.config.limits)
        })
        .await??;
    Ok((update, 0))
}
