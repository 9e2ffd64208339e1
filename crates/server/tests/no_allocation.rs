//! Once an episode is warm (its trace at capacity), applying a checked frame allocates
//! nothing: this binary counts every heap allocation of the process while an episode
//! takes hundreds of frames, decisions, unseen targets, unknown and repeated labels
//! included. It runs without libtest's harness (a plain `main`), so that no other
//! thread allocates while the count runs. The same count bounds the live heap of an
//! open episode at the server's default settings.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::alloc::System;
use std::collections::HashMap;

use stats_alloc::{INSTRUMENTED_SYSTEM, Region, StatsAlloc};
use t2reward_affordance::{ImageSize, Rect};
use t2reward_filter::FilterConfig;
use t2reward_server::core::episode::{Episode, EpisodeInit};
use t2reward_server::core::frame::{CheckedDetection, CheckedFrame, ObjectRef};
use t2reward_server::limits::RequestLimits;
use t2reward_vlm::plan::{Plan, Subgoal};

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

const TRACE_LENGTH: u32 = 32;

fn inside(container: &str) -> String {
    format!(
        "def satisfied(boxes):\n    c = boxes[\"{container}\"]\n    return shrink(c, 0.2 * c.width, 0.2 * c.height)\n\n\
         def unsatisfied(boxes):\n    return workspace() - satisfied(boxes)\n"
    )
}

/// Two subgoals: the red cube into the red bowl, the blue cube into the blue bowl.
fn episode() -> Episode {
    let subgoal = |cube: &str, bowl: &str| Subgoal {
        text: format!("The {cube} is inside the {bowl}."),
        target: cube.into(),
        references: vec![bowl.into()],
        initially_satisfied: false,
        affordance: inside(bowl),
    };
    let init = EpisodeInit {
        task: "Put each cube in the bowl of its colour".into(),
        labels: HashMap::new(),
        image: ImageSize::new(640, 480),
        plan: Plan {
            objects: ["red cube", "red bowl", "blue cube", "blue bowl"]
                .map(String::from)
                .to_vec(),
            subgoals: vec![
                subgoal("red cube", "red bowl"),
                subgoal("blue cube", "blue bowl"),
            ],
        },
        filter: FilterConfig {
            seed: 11,
            decision_interval: 4,
            ..FilterConfig::default()
        },
        trace_length: TRACE_LENGTH,
        max_frame_cost: RequestLimits::default().max_frame_cost,
    };
    let bowl = |label| CheckedDetection {
        object: ObjectRef::Label(label),
        rect: Rect::new(400.0, 250.0, 500.0, 330.0).unwrap(),
        score: 1.0,
    };
    Episode::new(init, &[bowl("red bowl"), bowl("blue bowl")]).unwrap()
}

/// The detections of frame `i`: the red cube slides into its bowl; the blue cube is
/// missing every third frame; an unknown label and a repeated one now and then. The
/// blue bowl is named by its index in the plan's objects, as batched clients do.
fn detections(i: u64) -> Vec<CheckedDetection<'static>> {
    let t = (i as f64 / 200.0).min(1.0);
    let (cx, cy) = (115.0 + t * (450.0 - 115.0), 315.0 + t * (290.0 - 315.0));
    let square = |x: f64, y: f64| Rect::new(x - 15.0, y - 15.0, x + 15.0, y + 15.0).unwrap();
    let detection = |label, rect| CheckedDetection {
        object: ObjectRef::Label(label),
        rect,
        score: 0.9,
    };
    let mut list = vec![
        detection("red cube", square(cx, cy)),
        detection("red bowl", Rect::new(400.0, 250.0, 500.0, 330.0).unwrap()),
        CheckedDetection {
            object: ObjectRef::Index(3),
            ..detection("", Rect::new(100.0, 250.0, 200.0, 330.0).unwrap())
        },
    ];
    if !i.is_multiple_of(3) {
        list.push(detection("blue cube", square(300.0, 100.0)));
    }
    if i.is_multiple_of(7) {
        list.push(detection("green cube", square(50.0, 50.0)));
    }
    if i.is_multiple_of(11) {
        list.push(detection("red cube", square(cx + 2.0, cy)));
    }
    list
}

fn main() {
    applying_a_frame_to_a_warm_episode_allocates_nothing();
    println!("test applying_a_frame_to_a_warm_episode_allocates_nothing ... ok");
    an_episode_of_four_subgoals_holds_at_most_16_kib_after_300_frames();
    println!("test an_episode_of_four_subgoals_holds_at_most_16_kib_after_300_frames ... ok");
}

/// The load benchmark's episode: four cubes each going into the bowl of its colour, K =
/// 100, the server's default filter and trace. Its live heap, counted from before it is
/// built to after 300 frames, is what an open episode costs the server beyond the
/// registry's entry.
fn an_episode_of_four_subgoals_holds_at_most_16_kib_after_300_frames() {
    let colours = ["red", "green", "blue", "yellow"];
    let objects: Vec<String> = colours
        .iter()
        .map(|c| format!("{c} cube"))
        .chain(colours.iter().map(|c| format!("{c} bowl")))
        .collect();
    let subgoals = colours
        .iter()
        .map(|c| Subgoal {
            text: format!("The {c} cube is inside the {c} bowl."),
            target: format!("{c} cube"),
            references: vec![format!("{c} bowl")],
            initially_satisfied: false,
            affordance: inside(&format!("{c} bowl")),
        })
        .collect();
    let frame = |i: u64| -> Vec<t2reward_affordance::Detection> {
        let y = 100.0 + (i % 80) as f64 * 3.0;
        (0..4)
            .flat_map(|k| {
                let x = 80.0 + 150.0 * k as f64;
                [
                    t2reward_affordance::Detection::new(
                        format!("{} cube", colours[k]),
                        Rect::new(x - 15.0, y - 15.0, x + 15.0, y + 15.0).unwrap(),
                        0.9,
                    ),
                    t2reward_affordance::Detection::new(
                        format!("{} bowl", colours[k]),
                        Rect::new(x - 50.0, 330.0, x + 50.0, 410.0).unwrap(),
                        0.9,
                    ),
                ]
            })
            .collect()
    };
    let frames: Vec<Vec<t2reward_affordance::Detection>> = (0..300).map(frame).collect();
    let region = Region::new(GLOBAL);
    let init = EpisodeInit {
        task: "Place the cubes into the matching colored bowls".into(),
        labels: HashMap::new(),
        image: ImageSize::new(640, 480),
        plan: Plan { objects, subgoals },
        filter: FilterConfig {
            seed: 5,
            ..FilterConfig::default()
        },
        // The trace the server keeps when the client does not ask for one.
        trace_length: t2reward_server::grpc::convert::DEFAULT_TRACE_LENGTH,
        max_frame_cost: RequestLimits::default().max_frame_cost,
    };
    let first: Vec<CheckedDetection<'_>> = frames[0].iter().map(CheckedDetection::from).collect();
    let mut episode = Episode::new(init, &first).unwrap();
    drop(first);
    let opened = region.change();
    for (i, detections) in frames.iter().enumerate() {
        let checked: Vec<CheckedDetection<'_>> =
            detections.iter().map(CheckedDetection::from).collect();
        let frame = CheckedFrame {
            index: i as u64 + 1,
            decision: true,
            detections: &checked,
        };
        episode.apply(&frame).unwrap();
    }
    let streamed = region.change();
    let live = |c: stats_alloc::Stats| c.bytes_allocated as i64 - c.bytes_deallocated as i64;
    println!(
        "live heap of one episode: {} bytes open, {} bytes after 300 frames",
        live(opened),
        live(streamed)
    );
    assert_eq!(episode.counters().frames, 300);
    assert!(
        live(streamed) <= 16 * 1024,
        "an open episode holds {} bytes after 300 frames",
        live(streamed)
    );
}

fn applying_a_frame_to_a_warm_episode_allocates_nothing() {
    let mut episode = episode();
    let frames: Vec<Vec<CheckedDetection<'static>>> = (0..600).map(detections).collect();
    let apply = |episode: &mut Episode, i: usize| {
        let frame = CheckedFrame {
            index: i as u64,
            decision: i.is_multiple_of(5),
            detections: &frames[i],
        };
        episode
            .apply(&frame)
            .unwrap()
            .map_or(0.0, |d| d.reward + d.h_hat[0] + d.delta[1])
    };
    // Warm: the trace fills to capacity and every buffer reaches its frame's size.
    let warm = 2 * TRACE_LENGTH as usize;
    let mut sum = 0.0;
    for i in 0..warm {
        sum += apply(&mut episode, i);
    }
    let region = Region::new(GLOBAL);
    for i in warm..frames.len() {
        sum += apply(&mut episode, i);
    }
    let change = region.change();
    assert!(sum.is_finite());
    // Reached the paths the count is meant to cover.
    let counters = episode.counters();
    assert_eq!(counters.frames, 600);
    assert!(counters.decisions > 100, "{counters:?}");
    assert!(counters.unobserved > 0, "{counters:?}");
    assert!(counters.unknown_labels > 0, "{counters:?}");
    assert!(counters.duplicate_labels > 0, "{counters:?}");
    assert_eq!(episode.trace().len(), TRACE_LENGTH as usize);
    assert_eq!(
        (change.allocations, change.reallocations),
        (0, 0),
        "heap activity while applying frames: {change:?}"
    );
}
