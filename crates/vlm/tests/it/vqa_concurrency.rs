//! The initial-status VQA runs one query per subgoal, concurrently: with every answer
//! delayed, the server sees all of them in flight at once.

use crate::common;

use std::time::Duration;

use common::scene;
use t2reward_fake_vlm::FakeStage;
use t2reward_vlm::plan::{PlanOverrides, SubgoalSpec};

#[tokio::test]
async fn four_status_queries_overlap() {
    let (vlm, planner) = common::fake_vlm_planner().await;
    vlm.script(|s| {
        s.delay
            .insert(FakeStage::Status, Duration::from_millis(200));
    });
    let mut request = scene::request();
    let subgoal = |cube: &str, reference: &str| SubgoalSpec {
        text: format!("The {cube} is inside the {reference}."),
        target: cube.into(),
        references: vec![reference.into()],
    };
    // Objects, subgoals and programs given: only the four status queries remain.
    let objects: Vec<String> = scene::detections()
        .iter()
        .map(|d| d.label.clone())
        .collect();
    let subgoals = vec![
        subgoal("red cube", "red bowl"),
        subgoal("green cube", "green bowl"),
        subgoal("blue cube", "gray tray"),
        subgoal("red cube", "gray tray"),
    ];
    let affordances = subgoals
        .iter()
        .map(|s| {
            format!(
                "{}\n",
                t2reward_fake_vlm::satisfied_program(&s.references[0])
            )
        })
        .collect();
    request.overrides = PlanOverrides {
        objects,
        subgoals,
        initial_status: Vec::new(),
        affordances,
    };
    let outcome = planner.plan(&request).await.unwrap();
    assert_eq!(vlm.count(FakeStage::Status), 4);
    assert_eq!(vlm.calls().len(), 4);
    assert_eq!(
        vlm.peak_concurrency(),
        4,
        "the four VQA queries did not overlap"
    );
    assert_eq!(common::h0(&outcome.plan), [false, false, true, true]);
}

#[tokio::test]
async fn the_concurrency_limit_holds() {
    let (vlm, planner) = common::fake_vlm_planner_with(|c| c.concurrency = 2).await;
    vlm.script(|s| {
        s.delay
            .insert(FakeStage::Status, Duration::from_millis(100));
        s.delay
            .insert(FakeStage::Satisfied, Duration::from_millis(100));
        s.delay
            .insert(FakeStage::Unsatisfied, Duration::from_millis(100));
    });
    planner.plan(&scene::request()).await.unwrap();
    // Three status and three program chains could run at once; the limit is two.
    assert_eq!(vlm.peak_concurrency(), 2);
}
