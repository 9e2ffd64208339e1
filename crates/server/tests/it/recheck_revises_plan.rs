//! Recheck through the real server: a missed object revises the plan, subgoals that
//! did not change keep their filter state, the new one starts from its initial status,
//! and frames go on with the revised plan. Nothing missed changes nothing.

use crate::common;

use t2reward_fake_vlm::scene;
use t2reward_proto::v1 as pb;
use t2reward_proto::v1::reward_service_client::RewardServiceClient;
use tonic::transport::Channel;

/// A frame of the PlaceSameColor scene with the red cube at the red bowl's centre.
fn red_cube_in_bowl(index: u64, with_blue_bowl: bool) -> pb::Frame {
    let mut detections = common::scene_detections();
    detections[1] = common::detection("red cube", common::bbox(405.0, 280.0, 435.0, 310.0));
    if with_blue_bowl {
        detections.push(common::detection(
            "blue bowl",
            common::bbox(380.0, 360.0, 460.0, 430.0),
        ));
    }
    pb::Frame {
        index,
        detections,
        decision: true,
    }
}

#[tokio::test]
async fn a_missed_object_revises_the_plan_and_keeps_unchanged_subgoals() {
    let vlm = t2reward_fake_vlm::FakeVlm::start().await;
    let server = common::start_with_vlm(&vlm.openai_url(), |_| {}).await;
    let mut client = common::client(&server).await;
    let opened = common::open(&mut client, common::place_same_color_episode()).await;
    let id = opened.episode_id;
    let plan = opened.plan.unwrap();
    let texts: Vec<&str> = plan.subgoals.iter().map(|s| s.text.as_str()).collect();
    assert_eq!(texts, scene::SUBGOALS);

    let frames: Vec<pb::Frame> = (1..=20).map(|i| red_cube_in_bowl(i, false)).collect();
    let pushed = common::push(&mut client, &id, frames).await.unwrap();
    let before = pushed.h_hat.clone();
    assert!(before[0] > 0.5, "the red cube is in its bowl: {before:?}");

    // Nothing missed: the plan and the state stay.
    let unchanged = recheck(&mut client, &id).await;
    assert!(!unchanged.changed);
    assert_eq!(unchanged.previous_subgoal, [0, 1, 2]);

    vlm.script(|s| {
        s.recheck_finds = vec!["a blue bowl".into()];
        s.subgoals = vec![
            "The red cube is inside the red bowl.".into(),
            "The green cube is inside the green bowl.".into(),
            "The blue cube is inside the blue bowl.".into(),
        ];
    });
    let revised = recheck(&mut client, &id).await;
    assert!(revised.changed);
    assert_eq!(revised.added_objects, ["blue bowl"]);
    assert_eq!(revised.previous_subgoal, [0, 1, -1]);
    let plan = revised.plan.unwrap();
    assert!(
        plan.objects.iter().any(|o| o == "blue bowl"),
        "{:?}",
        plan.objects
    );
    assert_eq!(
        plan.subgoals[2].text,
        "The blue cube is inside the blue bowl."
    );
    assert!(revised.setup.unwrap().queries > 0);

    let state = common::episode_state(&mut client, &id).await;
    assert_eq!(
        state.h_hat[..2],
        before[..2],
        "unchanged subgoals keep their state"
    );
    assert_eq!(
        state.h_hat[2],
        if plan.subgoals[2].initially_satisfied {
            1.0
        } else {
            0.0
        }
    );
    assert_eq!(state.plan.unwrap().subgoals.len(), 3);

    // Frames go on under the revised plan, the blue bowl now tracked.
    let more = common::push(&mut client, &id, vec![red_cube_in_bowl(21, true)])
        .await
        .unwrap();
    assert_eq!(more.frames_seen, 21);
    assert_eq!(more.updates.len(), 1);
    assert!(more.h_hat[0] > 0.5);
    server.shutdown().await;
}

/// Recheck with a new image and no detections, which must succeed.
async fn recheck(
    client: &mut RewardServiceClient<Channel>,
    episode_id: &str,
) -> pb::RecheckResponse {
    client
        .recheck(pb::RecheckRequest {
            episode_id: episode_id.to_owned(),
            image: common::png(640, 480),
            detections: vec![],
        })
        .await
        .unwrap()
        .into_inner()
}
