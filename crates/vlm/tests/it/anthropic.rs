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

#[tokio::test]
async fn an_image_over_the_messages_api_limit_is_refused_before_sending() {
    let vlm = FakeVlm::start().await;
    let planner = config(&vlm.anthropic_url())
        .build_planner_with_key(Some(ApiKey::new(ANTHROPIC_KEY)))
        .unwrap();
    // Noise does not compress: about 4.2 MB of PNG, 5.6 MB in base64.
    let mut state = 1u32;
    let noise = image::RgbImage::from_fn(1400, 1000, |_, _| {
        state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        let [a, b, c, _] = state.to_le_bytes();
        image::Rgb([a, b, c])
    });
    let mut png = std::io::Cursor::new(Vec::new());
    noise.write_to(&mut png, image::ImageFormat::Png).unwrap();
    let request = t2reward_vlm::planner::SetupRequest {
        image: Some(t2reward_vlm::query::PromptImage::from_encoded(png.into_inner()).unwrap()),
        ..scene::request()
    };
    let err = planner.plan(&request).await.unwrap_err();
    assert_eq!(
        err.kind(),
        t2reward_vlm::error::ErrorKind::InvalidArgument,
        "{err}"
    );
    assert_eq!(err.specific_kind(), Some("image_too_large_for_vlm"));
    assert!(
        err.to_string()
            .contains("over the 5242880 the anthropic backend accepts"),
        "{err}"
    );
    assert_eq!(vlm.requests(), 0, "nothing was sent");
}

#[test]
fn anthropic_needs_a_key() {
    let err = config("http://127.0.0.1:1")
        .build_planner_with_key(None)
        .unwrap_err();
    assert!(matches!(err, VlmConfigError::MissingApiKey { .. }), "{err}");
    assert!(err.to_string().contains("T2REWARD_VLM_API_KEY"));
}
