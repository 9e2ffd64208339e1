//! The Set-of-Mark re-check draws the tracked boxes on a new image and asks for missed
//! objects; a new object regenerates the plan, keeping the subgoals that did not change.

use crate::common;

use std::time::Duration;

use common::scene;
use t2reward_affordance::ImageSize;
use t2reward_fake_vlm::FakeStage;
use t2reward_vlm::planner::RecheckRequest;
use t2reward_vlm::planner::SetupPlanner;
use t2reward_vlm::report::StageSource;
use t2reward_vlm::rules::RulesPlanner;
use t2reward_vlm::stage::Stage;

fn recheck_request(plan: t2reward_vlm::plan::Plan) -> RecheckRequest {
    RecheckRequest {
        task: scene::TASK.to_owned(),
        image: scene::image(),
        image_size: ImageSize::new(640, 480),
        plan,
        boxes: scene::detections(),
        limits: t2reward_vlm::plan::PlanLimits::default(),
        deadline: tokio::time::Instant::now() + Duration::from_secs(30),
    }
}

#[tokio::test]
async fn nothing_missed_keeps_the_plan() {
    let (vlm, planner) = common::fake_vlm_planner().await;
    let plan = planner.plan(&scene::request()).await.unwrap().plan;
    let before = vlm.calls().len();
    let outcome = planner
        .recheck(&recheck_request(plan.clone()))
        .await
        .unwrap();
    assert!(!outcome.changed);
    assert_eq!(outcome.plan, plan);
    assert_eq!(outcome.previous, [Some(0), Some(1), Some(2)]);
    assert_eq!(vlm.calls().len(), before + 1);
    let som = vlm
        .calls()
        .into_iter()
        .find(|c| c.stage == FakeStage::Recheck)
        .unwrap();
    assert!(som.has_image);
    // The marks are listed with their numbers, in the order of the boxes.
    assert!(
        som.user.contains("1: gray tray\n2: red cube"),
        "{}",
        som.user
    );
}

#[tokio::test]
async fn a_missed_object_regenerates_the_plan_and_keeps_unchanged_subgoals() {
    let (vlm, planner) = common::fake_vlm_planner().await;
    let plan = planner.plan(&scene::request()).await.unwrap().plan;

    vlm.script(|s| {
        s.recheck_finds = vec!["a blue bowl".into(), "the red cube".into()];
        s.subgoals = vec![
            "The red cube is inside the red bowl.".into(),
            "The green cube is inside the green bowl.".into(),
            "The blue cube is inside the blue bowl.".into(),
        ];
    });
    let before = vlm.calls().len();
    let outcome = planner
        .recheck(&recheck_request(plan.clone()))
        .await
        .unwrap();
    assert!(outcome.changed);
    // "the red cube" is tracked already; only the bowl is new.
    assert_eq!(outcome.added_objects, ["blue bowl"]);
    assert_eq!(outcome.plan.objects.last().unwrap(), "blue bowl");
    assert_eq!(outcome.previous, [Some(0), Some(1), None]);
    assert_eq!(outcome.plan.subgoals[0], plan.subgoals[0]);
    assert_eq!(outcome.plan.subgoals[1], plan.subgoals[1]);
    let new = &outcome.plan.subgoals[2];
    assert_eq!(new.references, ["blue bowl"]);
    assert!(new.affordance.contains("boxes[\"blue bowl\"]"));
    assert!(!new.initially_satisfied);
    // One SoM query, one subgoal query, then status and programs for the new subgoal only.
    assert_eq!(vlm.calls().len(), before + 5);
    assert_eq!(
        common::stages(&outcome.report),
        [
            (Stage::Recheck, 1, StageSource::Vlm),
            (Stage::Subgoals, 1, StageSource::Vlm),
            (Stage::InitialStatus, 1, StageSource::Vlm),
            (Stage::Affordances, 2, StageSource::Vlm),
        ]
    );
}

#[tokio::test]
async fn a_missed_object_takes_the_label_of_its_detection() {
    let (vlm, planner) = common::fake_vlm_planner().await;
    let plan = planner.plan(&scene::request()).await.unwrap().plan;
    vlm.script(|s| {
        s.recheck_finds = vec!["the small round blue bowl".into()];
        s.subgoals = vec![
            "The red cube is inside the red bowl.".into(),
            "The green cube is inside the green bowl.".into(),
            "The blue cube is inside the blue bowl.".into(),
        ];
    });
    let mut request = recheck_request(plan);
    let mut bowl = request.boxes[0].clone();
    bowl.label = "blue bowl".into();
    request.boxes.push(bowl);
    let outcome = planner.recheck(&request).await.unwrap();
    // Not "small round blue bowl": the frames call it "blue bowl".
    assert_eq!(outcome.added_objects, ["blue bowl"]);
    assert_eq!(outcome.plan.subgoals[2].references, ["blue bowl"]);
}

#[tokio::test]
async fn rules_recheck_adds_detected_labels() {
    let task = "Put the red cube in the red bowl";
    let mut detections = scene::detections();
    detections.retain(|d| d.label == "red cube" || d.label == "red bowl");
    let request = t2reward_vlm::planner::SetupRequest {
        task: task.into(),
        image: None,
        image_size: ImageSize::new(640, 480),
        initial_detections: detections,
        overrides: Default::default(),
        limits: t2reward_vlm::plan::PlanLimits::default(),
        deadline: tokio::time::Instant::now() + Duration::from_secs(5),
    };
    let planner = RulesPlanner::new();
    let plan = planner.plan(&request).await.unwrap().plan;
    let mut recheck = recheck_request(plan.clone());
    recheck.task = task.into();
    let outcome = planner.recheck(&recheck).await.unwrap();
    assert!(outcome.changed);
    assert_eq!(
        outcome.added_objects,
        ["gray tray", "green cube", "blue cube", "green bowl"]
    );
    assert_eq!(outcome.plan.subgoals.len(), 1);
    assert_eq!(outcome.previous, [Some(0)]);
}
