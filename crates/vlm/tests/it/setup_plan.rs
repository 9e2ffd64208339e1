//! A full setup against the fake OpenAI-compatible server yields the expected plan,
//! with well-formed requests and a truthful report.

use crate::common;

use common::scene;
use t2reward_fake_vlm::{FakeStage, MODEL};
use t2reward_vlm::error::ErrorKind;
use t2reward_vlm::report::StageSource;
use t2reward_vlm::stage::Stage;

#[tokio::test]
async fn full_setup_yields_the_expected_plan() {
    let (vlm, planner) = common::fake_vlm_planner().await;
    let outcome = planner.plan(&scene::request()).await.unwrap();
    assert!(vlm.violations().is_empty(), "{:?}", vlm.violations());

    let plan = &outcome.plan;
    assert_eq!(
        plan.objects,
        [
            "red cube",
            "green cube",
            "blue cube",
            "gray tray",
            "red bowl",
            "green bowl"
        ]
    );
    let texts: Vec<&str> = plan.subgoals.iter().map(|s| s.text.as_str()).collect();
    assert_eq!(texts, scene::SUBGOALS);
    let objects: Vec<(&str, Vec<&str>)> = plan
        .subgoals
        .iter()
        .map(|s| {
            (
                s.target.as_str(),
                s.references.iter().map(String::as_str).collect(),
            )
        })
        .collect();
    assert_eq!(
        objects,
        [
            ("red cube", vec!["red bowl"]),
            ("green cube", vec!["green bowl"]),
            ("blue cube", vec!["gray tray"]),
        ]
    );
    assert_eq!(common::h0(plan), [false, false, true]);
    for subgoal in &plan.subgoals {
        let reference = &subgoal.references[0];
        assert!(subgoal.affordance.starts_with("def satisfied(boxes):"));
        assert!(subgoal.affordance.contains("def unsatisfied(boxes):"));
        assert!(
            subgoal
                .affordance
                .contains(&format!("boxes[\"{reference}\"]"))
        );
    }

    // Two object queries, one subgoal query, one VQA and two programs per subgoal.
    assert_eq!(vlm.count(FakeStage::Caption), 1);
    assert_eq!(vlm.count(FakeStage::ObjectList), 1);
    assert_eq!(vlm.count(FakeStage::Subgoals), 1);
    assert_eq!(vlm.count(FakeStage::Status), 3);
    assert_eq!(vlm.count(FakeStage::Satisfied), 3);
    assert_eq!(vlm.count(FakeStage::Unsatisfied), 3);
    assert_eq!(vlm.calls().len(), 12);

    // The known labels reach the object prompts; the unsatisfied prompt shows the
    // satisfied program; the affordance system prompt holds the language reference.
    let calls = vlm.calls();
    let list = calls
        .iter()
        .find(|c| c.stage == FakeStage::ObjectList)
        .unwrap();
    assert!(
        list.user
            .contains("gray tray, red cube, green cube, blue cube, red bowl, green bowl"),
        "{}",
        list.user
    );
    let unsat = calls
        .iter()
        .find(|c| c.stage == FakeStage::Unsatisfied)
        .unwrap();
    assert!(unsat.user.contains("def satisfied(boxes):"));
    assert!(
        unsat
            .system
            .contains(t2reward_vlm::prompts::AFFORDANCE_LANGUAGE_REFERENCE.trim())
    );

    let report = &outcome.report;
    assert_eq!(report.backend, "openai");
    assert_eq!(report.model, MODEL);
    assert_eq!(report.queries, 12);
    assert!(!report.cache_hit);
    assert_eq!(
        common::stages(report),
        [
            (Stage::Objects, 2, StageSource::Vlm),
            (Stage::Subgoals, 1, StageSource::Vlm),
            (Stage::InitialStatus, 3, StageSource::Vlm),
            (Stage::Affordances, 6, StageSource::Vlm),
        ]
    );
    assert!(report.warnings.is_empty(), "{:?}", report.warnings);
}

#[tokio::test]
async fn batched_status_asks_once() {
    let (vlm, planner) =
        common::fake_vlm_planner_with(|c| c.vqa_mode = t2reward_vlm::config::VqaMode::Batched)
            .await;
    let outcome = planner.plan(&scene::request()).await.unwrap();
    assert_eq!(common::h0(&outcome.plan), [false, false, true]);
    assert_eq!(vlm.count(FakeStage::BatchedStatus), 1);
    assert_eq!(vlm.count(FakeStage::Status), 0);
}

#[tokio::test]
async fn fuzzy_subgoal_objects_are_warned_and_unknown_ones_fail_clearly() {
    let (vlm, planner) = common::fake_vlm_planner().await;
    vlm.script(|s| {
        s.subgoals = vec![
            "The red cub is inside the red bowl.".into(),
            "The green cube is inside the green bowl.".into(),
        ];
    });
    let outcome = planner.plan(&scene::request()).await.unwrap();
    assert_eq!(outcome.plan.subgoals[0].target, "red cube");
    assert!(
        outcome
            .report
            .warnings
            .iter()
            .any(|w| w.contains("\"red cub\"") && w.contains("\"red cube\"")),
        "{:?}",
        outcome.report.warnings
    );

    let (_vlm, err) =
        common::failed_setup(|s| s.subgoals = vec!["The apple is on the plate.".into()]).await;
    common::assert_fails_at(&err, ErrorKind::Internal, Stage::Subgoals);
    let message = err.to_string();
    assert!(
        message.contains("\"red cube\", \"green cube\""),
        "{message}"
    );
    assert!(message.contains("The apple is on the plate."), "{message}");
}

#[tokio::test]
async fn the_token_limit_field_and_the_temperature_are_settings() {
    let vlm = t2reward_fake_vlm::FakeVlm::start().await;
    let planner = common::openai_planner(&vlm.openai_url());
    planner.plan(&scene::request()).await.unwrap();
    let calls = vlm.calls();
    assert!(
        calls
            .iter()
            .all(|c| c.token_limit == ("max_tokens", 1024) && c.temperature == 0.0),
        "{calls:?}"
    );

    // What OpenAI's newest models take instead.
    let vlm = t2reward_fake_vlm::FakeVlm::start().await;
    let config = t2reward_vlm::config::VlmConfig {
        token_limit_field: t2reward_vlm::config::TokenLimitField::MaxCompletionTokens,
        temperature: 1.0,
        max_tokens: 2000,
        ..common::openai_config(&vlm.openai_url())
    };
    config
        .build_planner()
        .unwrap()
        .plan(&scene::request())
        .await
        .unwrap();
    assert!(vlm.violations().is_empty(), "{:?}", vlm.violations());
    let calls = vlm.calls();
    assert!(!calls.is_empty());
    assert!(
        calls
            .iter()
            .all(|c| c.token_limit == ("max_completion_tokens", 2000) && c.temperature == 1.0),
        "{calls:?}"
    );
}

#[tokio::test]
async fn stages_that_run_side_by_side_report_their_own_time() {
    let (vlm, planner) = common::fake_vlm_planner().await;
    // The programs take a second per query; the yes/no questions answer at once.
    vlm.script(|s| {
        s.delay
            .insert(FakeStage::Satisfied, std::time::Duration::from_secs(1));
    });
    let outcome = planner.plan(&scene::request()).await.unwrap();
    let seconds = |stage| {
        outcome
            .report
            .stages
            .iter()
            .find(|s| s.stage == stage)
            .unwrap()
            .seconds
    };
    let (status, programs) = (seconds(Stage::InitialStatus), seconds(Stage::Affordances));
    assert!(programs >= 1.0, "{programs}");
    // Compared in one run: the status stage is not charged the programs' wait.
    assert!(
        status < programs / 3.0,
        "status {status} s, programs {programs} s"
    );
}

#[tokio::test]
async fn the_compact_reference_fits_small_contexts_and_plans_the_same_scene() {
    use t2reward_vlm::config::LanguageReference;
    let (vlm, planner) = common::fake_vlm_planner_with(|c| {
        c.language_reference = LanguageReference::Compact;
    })
    .await;
    let outcome = planner.plan(&scene::request()).await.unwrap();
    assert_eq!(outcome.plan.subgoals.len(), 3);
    let calls = vlm.calls();
    let satisfied = calls
        .iter()
        .find(|c| c.stage == FakeStage::Satisfied)
        .unwrap();
    assert!(
        satisfied
            .system
            .contains(LanguageReference::Compact.text().trim())
    );
    assert!(
        !satisfied
            .system
            .contains(LanguageReference::Full.text().trim())
    );
    // The affordance prompt with the compact reference, against the full one: a 4k
    // context then has room for the answer's 1,024 tokens (4 bytes a token).
    let full = LanguageReference::Full.text().len();
    let prompt = satisfied.system.len() + satisfied.user.len();
    assert!(
        prompt + 4 * 1024 < 4 * 4096 && prompt + full > 4 * 4096 - 4 * 1024,
        "{prompt}"
    );
    // Plans made with either reference are not served to the other from the cache.
    let prompts = t2reward_vlm::prompts::PromptSet::embedded().unwrap();
    let compact = prompts
        .clone()
        .with_language_reference(LanguageReference::Compact);
    assert_ne!(prompts.version(), compact.version());
}
