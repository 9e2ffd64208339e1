//! A program that does not compile is sent back with the compiler's line:column error,
//! and the repaired program is accepted.

use crate::common;

use common::scene;
use t2reward_fake_vlm::FakeStage;
use t2reward_vlm::error::{ErrorKind, SetupError};

#[tokio::test]
async fn repair_prompt_fixes_a_broken_program() {
    let (vlm, planner) = common::fake_vlm_planner().await;
    vlm.script(|s| s.broken_satisfied = true);
    let outcome = planner.plan(&scene::request()).await.unwrap();

    assert_eq!(vlm.count(FakeStage::Satisfied), 3);
    assert_eq!(vlm.count(FakeStage::Repair), 3, "one repair per subgoal");
    let repair = vlm
        .calls()
        .into_iter()
        .find(|c| c.stage == FakeStage::Repair)
        .unwrap();
    // The compiler's error, with its position and the misspelt name, reaches the VLM.
    assert!(repair.user.contains("shrnk"), "{}", repair.user);
    assert!(
        repair.user.contains("3:"),
        "no line:column in {}",
        repair.user
    );
    for subgoal in &outcome.plan.subgoals {
        assert!(!subgoal.affordance.contains("shrnk"));
        assert!(subgoal.affordance.contains("return shrink(r"));
    }
    assert_eq!(outcome.report.stages[3].queries, 9);
    assert_eq!(
        outcome
            .report
            .warnings
            .iter()
            .filter(|w| w.contains("compiled after 1 repair"))
            .count(),
        3
    );
}

#[tokio::test]
async fn one_repair_prompt_names_every_mistake_of_sloppy_code() {
    // One repair allowed: enough only if the prompt lists all three mistakes at once.
    let (vlm, planner) = common::fake_vlm_planner_with(|c| c.repair_attempts = 1).await;
    vlm.script(|s| s.sloppy_satisfied = true);
    let outcome = planner.plan(&scene::request()).await.unwrap();
    assert_eq!(vlm.count(FakeStage::Repair), 3, "one repair per subgoal");
    let repair = vlm
        .calls()
        .into_iter()
        .find(|c| c.stage == FakeStage::Repair)
        .unwrap();
    for (at, says) in [
        ("3:5:", "loops are not supported"),
        ("5:10:", "augmented assignment"),
        ("6:5:", "imports are not supported"),
    ] {
        assert!(
            repair.user.contains(&format!("{at} {says}")),
            "no {at} {says} in {}",
            repair.user
        );
    }
    assert!(
        outcome
            .report
            .warnings
            .iter()
            .all(|w| !w.contains("rules planner's program")),
        "repaired, not replaced: {:?}",
        outcome.report.warnings
    );
}

#[tokio::test]
async fn a_program_that_never_compiles_falls_back_to_its_relations_program() {
    let (vlm, planner) = common::fake_vlm_planner_with(|c| c.repair_attempts = 0).await;
    vlm.script(|s| s.broken_satisfied = true);
    let outcome = planner.plan(&scene::request()).await.unwrap();
    let fallbacks: Vec<&String> = outcome
        .report
        .warnings
        .iter()
        .filter(|w| w.contains("using the rules planner's program for its relation"))
        .collect();
    assert_eq!(fallbacks.len(), 3, "{:?}", outcome.report.warnings);
    assert!(fallbacks[0].contains("shrnk"), "{}", fallbacks[0]);
    for subgoal in &outcome.plan.subgoals {
        assert!(
            !subgoal.affordance.contains("shrnk"),
            "{}",
            subgoal.affordance
        );
    }
}

#[tokio::test]
async fn a_program_that_never_compiles_for_an_unknown_relation_is_internal() {
    let (_vlm, err) = common::failed_setup_with(
        |c| c.repair_attempts = 0,
        |s| {
            s.broken_satisfied = true;
            s.subgoals = scene::SUBGOALS
                .iter()
                .map(|sentence| {
                    sentence
                        .replace("inside", "near")
                        .replace("on top of", "near")
                })
                .collect();
        },
    )
    .await;
    assert_eq!(err.kind(), ErrorKind::Internal);
    assert!(
        matches!(
            err,
            SetupError::AffordanceRejected {
                function: "satisfied",
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("shrnk"), "{err}");
}

#[tokio::test]
async fn the_repair_prompt_keeps_the_task_the_subgoal_and_the_labels() {
    let (vlm, planner) = common::fake_vlm_planner().await;
    vlm.script(|s| s.broken_satisfied = true);
    planner.plan(&scene::request()).await.unwrap();
    let repair = vlm
        .calls()
        .into_iter()
        .find(|c| c.stage == FakeStage::Repair)
        .unwrap();
    assert!(
        repair
            .user
            .contains(&format!("Task: {}", scene::TASK.trim_end_matches('.'))),
        "{}",
        repair.user
    );
    assert!(repair.user.contains("Subgoal: The "), "{}", repair.user);
    assert!(
        repair.user.contains("Labels available in `boxes`"),
        "{}",
        repair.user
    );
}
