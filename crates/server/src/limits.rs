//! Bounds on what one request may carry. Each is configurable (`[limits]` in the config
//! file, `T2REWARD_LIMITS__*` in the environment); exceeding one is INVALID_ARGUMENT
//! (or RESOURCE_EXHAUSTED for sizes) with a message naming the field and the limit;
//! `grpc::validate` holds requests to them.

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RequestLimits {
    /// Encoded image size (OpenEpisode, Recheck), bytes.
    pub max_image_bytes: usize,
    /// Decoded image size, width x height.
    pub max_image_pixels: u64,
    /// Detections in one frame (and initial detections).
    pub max_detections_per_frame: usize,
    /// Frames in one PushFrames call or StepBatch message.
    pub max_frames_per_request: usize,
    /// Episodes in one OpenEpisodes call.
    pub max_open_per_request: usize,
    /// Bytes of one detection or object label.
    pub max_label_bytes: usize,
    /// Bytes of the task text.
    pub max_task_bytes: usize,
    /// Bytes of one affordance program (client-given or VLM-written).
    pub max_affordance_bytes: usize,
    /// Objects in a plan.
    pub max_objects: usize,
    /// Subgoals in a plan.
    pub max_subgoals: usize,
    /// Entries of OpenEpisode's free-form `labels`, and bytes of each key and value.
    pub max_request_labels: usize,
    pub max_request_label_bytes: usize,
    /// The most work one frame of an episode may take, in rectangle operations: its
    /// affordance programs at their worst plus 10 per particle and subgoal. The default
    /// is about 4 ms of one core; K = 10 000 particles on 32 subgoals fits.
    pub max_frame_cost: u64,
}

impl Default for RequestLimits {
    fn default() -> Self {
        Self {
            max_image_bytes: 16 * 1024 * 1024,
            max_image_pixels: 4096 * 4096,
            max_detections_per_frame: 256,
            max_frames_per_request: 1024,
            max_open_per_request: 256,
            max_label_bytes: 256,
            max_task_bytes: 4096,
            max_affordance_bytes: 16 * 1024,
            max_objects: 64,
            max_subgoals: 32,
            max_request_labels: 16,
            max_request_label_bytes: 64,
            max_frame_cost: 4_000_000,
        }
    }
}

impl RequestLimits {
    /// The bounds the setup pipeline holds a VLM's plan to.
    pub fn plan_limits(&self) -> t2reward_vlm::plan::PlanLimits {
        t2reward_vlm::plan::PlanLimits {
            max_objects: self.max_objects,
            max_subgoals: self.max_subgoals,
            max_affordance_bytes: self.max_affordance_bytes,
        }
    }

    /// The largest gRPC message the server decodes: an image at the limit plus room
    /// for the rest of the request.
    pub fn max_message_bytes(&self) -> usize {
        self.max_image_bytes.saturating_add(1024 * 1024)
    }
}
