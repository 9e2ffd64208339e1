//! The Anthropic backend sends the Messages API shape (x-api-key, anthropic-version,
//! system string, base64 image block) and plans like the OpenAI one.

use crate::common;

use common::scene;
use t2reward_fake_vlm::{ANTHROPIC_KEY, FakeStage, FakeVlm, Fault, MODEL};
use t2reward_vlm::api_key::ApiKey;
use t2reward_vlm::config::{BackendKind, VlmConfig, VlmConfigError};

fn config(url: &str) -> VlmConfig {
    VlmConfig {
        backend: BackendKind::Anthropic,
        base_url: Some(url.to_owned()),
        model: Some(MODEL.to_owned()),
        ..VlmConfig::default()
    }
}

#[tokio::test]
async fn anthropic_request_shape_and_plan() {
    let vlm = FakeVlm::start().await;
    let planner = config(&vlm.anthropic_url())
        .build_planner_with_key(Some(ApiKey::new(ANTHROPIC_KEY)))
        .unwrap();
    assert_eq!(planner.backend(), "anthropic");
    let outcome = planner.plan(&scene::request()).await.unwrap();
    assert!(vlm.violations().is_empty(), "{:?}", vlm.violations());
    assert!(vlm.calls().iter().all(|c| c.api == "anthropic"));
    let status = vlm
        .calls()
        .into_iter()
        .find(|c| c.stage == FakeStage::Status)
        .unwrap();
    assert!(status.has_image, "the VQA carries the image block");
    assert!(status.system.starts_with("You assist in controlling"));
    let texts: Vec<&str> = outcome
        .plan
        .subgoals
        .iter()
        .map(|s| s.text.as_str())
        .collect();
    assert_eq!(texts, scene::SUBGOALS);
}

#[tokio::test]
async fn a_wrong_key_is_rejected_and_not_retried() {
    let vlm = FakeVlm::start().await;
    let planner = config(&vlm.anthropic_url())
        .build_planner_with_key(Some(ApiKey::new("wrong")))
        .unwrap();
    let err = planner.plan(&scene::request()).await.unwrap_err();
    assert!(err.to_string().contains("HTTP 400"), "{err}");
    assert!(!err.to_string().contains("wrong"), "the key leaked: {err}");
    assert_eq!(vlm.violations().len(), 1);
}

#[tokio::test]
async fn an_answer_stopped_at_max_tokens_is_asked_again_then_reported() {
    let vlm = FakeVlm::start().await;
    vlm.script(|s| s.outage = Some(Fault::Truncated));
    let planner = config(&vlm.anthropic_url())
        .build_planner_with_key(Some(ApiKey::new(ANTHROPIC_KEY)))
        .unwrap();
    let err = planner.plan(&scene::request()).await.unwrap_err();
    assert_eq!(err.specific_kind(), Some("vlm_answer_truncated"), "{err}");
    assert!(err.to_string().contains("asked again with 2048"), "{err}");
    assert_eq!(vlm.requests(), 2);
}

#[test]
fn anthropic_needs_a_key() {
    let err = config("http://127.0.0.1:1")
        .build_planner_with_key(None)
        .unwrap_err();
    assert!(matches!(err, VlmConfigError::MissingApiKey { .. }), "{err}");
    assert!(err.to_string().contains("T2REWARD_VLM_API_KEY"));
}
