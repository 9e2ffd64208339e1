//! Any bytes, decoded with prost as each request the server takes from a client, and
//! run through the server's own validation:
//!
//! - StreamFramesRequest and PushFramesRequest: their frames applied to an open
//!   episode (the one-subgoal "inside" plan). A frame is answered or rejected with
//!   INVALID_ARGUMENT naming the frame and field; a rejected frame changes nothing
//!   (GetEpisode's view, trace included, is the same before and after); rewards and
//!   h_hat stay finite and in range.
//! - OpenEpisodeRequest: the whole of OpenEpisode's setup with the offline rules
//!   planner, under the default limits; a request that opens an episode then takes a
//!   frame.
//!
//! Nothing may panic.

#![no_main]

use std::collections::HashMap;
use std::sync::OnceLock;
use std::time::Duration;

use libfuzzer_sys::fuzz_target;
use prost::Message as _;
use t2reward_affordance::ImageSize;
use t2reward_filter::FilterConfig;
use t2reward_proto::v1 as pb;
use t2reward_server::config::FilterDefaults;
use t2reward_server::core::episode::{Episode, EpisodeInit};
use t2reward_server::core::error::{FieldPath, ServiceError};
use t2reward_server::grpc::convert;
use t2reward_server::grpc::service::apply_frame;
use t2reward_server::grpc::validate;
use t2reward_server::limits::RequestLimits;
use t2reward_vlm::RulesPlanner;
use t2reward_vlm::plan::{Plan, Subgoal};

fn limits() -> &'static RequestLimits {
    static LIMITS: OnceLock<RequestLimits> = OnceLock::new();
    LIMITS.get_or_init(RequestLimits::default)
}

fn runtime() -> &'static tokio::runtime::Runtime {
    static RUNTIME: OnceLock<tokio::runtime::Runtime> = OnceLock::new();
    RUNTIME.get_or_init(|| {
        match tokio::runtime::Builder::new_current_thread()
            .enable_time()
            .build()
        {
            Ok(runtime) => runtime,
            Err(error) => panic!("tokio runtime: {error}"),
        }
    })
}

/// A fresh episode: the red cube must end inside the red bowl, on a 640x480 image.
fn inside_episode() -> Episode {
    let program = "def satisfied(boxes):\n    c = boxes[\"red bowl\"]\n    return shrink(c, 0.2 * c.width, 0.2 * c.height)\n\n\
                   def unsatisfied(boxes):\n    return workspace() - satisfied(boxes)\n";
    let init = EpisodeInit {
        task: "Put the red cube in the red bowl".into(),
        labels: HashMap::new(),
        image: ImageSize::new(640, 480),
        plan: Plan {
            objects: vec!["red cube".into(), "red bowl".into()],
            subgoals: vec![Subgoal {
                text: "The red cube is inside the red bowl.".into(),
                target: "red cube".into(),
                references: vec!["red bowl".into()],
                initially_satisfied: false,
                affordance: program.into(),
            }],
        },
        filter: FilterConfig {
            particles: 64,
            seed: 7,
            ..FilterConfig::default()
        },
        trace_length: 64,
        max_frame_cost: RequestLimits::default().max_frame_cost,
    };
    match Episode::new(init, &[]) {
        Ok(episode) => episode,
        Err(error) => panic!("the fixed episode: {error}"),
    }
}

/// Applies `frame`; on error the episode's whole view must be unchanged.
fn apply_checked(episode: &mut Episode, frame: &pb::Frame) -> bool {
    let before = convert::describe(episode, true);
    match apply_frame(episode, frame, limits()) {
        Ok(update) => {
            if let Some(update) = update {
                assert!(update.reward.is_finite(), "reward {}", update.reward);
                assert_eq!(update.frame_index, frame.index);
            }
            assert!(
                episode.h_hat().iter().all(|h| (0.0..=1.0).contains(h)),
                "h_hat {:?}",
                episode.h_hat()
            );
            true
        }
        Err(error) => {
            assert!(
                matches!(
                    error,
                    ServiceError::InvalidFrame { .. } | ServiceError::InvalidArgument { .. }
                ),
                "frame {}: unexpected {error:?}",
                frame.index
            );
            assert_eq!(
                before,
                convert::describe(episode, true),
                "a rejected frame changed the episode: {error}"
            );
            false
        }
    }
}

fn frames(episode: &mut Episode, frames: &[pb::Frame]) {
    for frame in frames {
        if !apply_checked(episode, frame) {
            return;
        }
    }
}

fn open(request: pb::OpenEpisodeRequest) {
    let planner = RulesPlanner::new();
    let deadline = tokio::time::Instant::now() + Duration::from_secs(5);
    let opened = runtime().block_on(async {
        // Inside the runtime: the setup reads tokio's clock.
        let defaults = FilterDefaults::default();
        t2reward_server::grpc::setup::open_episode(&planner, request, limits(), &defaults, deadline)
            .await
    });
    if let Ok((mut episode, _report)) = opened {
        let size = episode.image();
        let (w, h) = (size.width as f32, size.height as f32);
        let labels: Vec<String> = episode.plan().objects.clone();
        let detections = labels
            .iter()
            .enumerate()
            // Every other object by its index, as batched clients name them.
            .map(|(i, label)| pb::Detection {
                label: if i % 2 == 0 { label.clone() } else { String::new() },
                label_index: (i % 2 == 1).then_some(i as u32),
                r#box: Some(pb::BoundingBox {
                    x1: w * 0.1 + i as f32,
                    y1: h * 0.1,
                    x2: w * 0.5 + i as f32,
                    y2: h * 0.5,
                }),
                score: 0.9,
            })
            .collect();
        apply_checked(
            &mut episode,
            &pb::Frame {
                index: 0,
                detections,
                decision: true,
            },
        );
    }
}

fuzz_target!(|data: &[u8]| {
    if let Ok(request) = pb::StreamFramesRequest::decode(data)
        && let Some(frame) = &request.frame
    {
        frames(&mut inside_episode(), std::slice::from_ref(frame));
    }
    if let Ok(request) = pb::PushFramesRequest::decode(data) {
        // The server checks the count first, then applies in order until one fails.
        if validate::count(
            FieldPath::new("frames"),
            request.frames.len(),
            limits().max_frames_per_request,
        )
        .is_ok()
        {
            frames(&mut inside_episode(), &request.frames);
        }
    }
    if let Ok(request) = pb::StepBatchRequest::decode(data)
        && validate::count(
            FieldPath::new("frames"),
            request.frames.len(),
            limits().max_frames_per_request,
        )
        .is_ok()
    {
        // Entries fail on their own: every entry's frame is tried, in order.
        let mut episode = inside_episode();
        for entry in &request.frames {
            if let Some(frame) = &entry.frame {
                apply_checked(&mut episode, frame);
            }
        }
    }
    if let Ok(request) = pb::OpenEpisodeRequest::decode(data) {
        open(request);
    }
});
