//! A faulty VLM behind the real server: each fault ends OpenEpisode with its documented
//! status before the client's deadline (slow: DEADLINE_EXCEEDED naming the stage;
//! 500, 429, dropped connections: UNAVAILABLE; garbage: INTERNAL quoting the answer; an
//! endless body: INTERNAL once 8 MiB are read; a plan of the wrong size:
//! INVALID_ARGUMENT or INTERNAL; credentials the upstream echoes: redacted), and leaves the server
//! healthy: health SERVING, an episode opened before the fault streams on, and a new
//! episode opens once the VLM recovers.
//!
//! Every call carries a `grpc-timeout`. The server's transport answers CANCELLED once
//! that runs out, so a call that ends with the documented code ended within it.

use crate::common;
use crate::common::Served as _;

use std::time::Duration;

use common::vlm_scene::{DEADLINE, VlmScene};
use futures::FutureExt as _;
use t2reward_fake_vlm::{FakeStage, Fault, Script};
use t2reward_proto::v1 as pb;
use t2reward_server::config::Config;
use tonic::Code;

/// A fault of the VLM during a setup, and the status the setup must end with.
struct FaultCase {
    name: &'static str,
    config: fn(&mut Config),
    fault: fn(&mut Script),
    deadline: Duration,
    code: Code,
    kind: &'static str,
    /// Parts of the status message.
    says: &'static [&'static str],
    /// The requests the VLM got, where the case counts them.
    requests: Option<usize>,
}

const FAULTS: &[FaultCase] = &[
    FaultCase {
        name: "a slow VLM ends with DEADLINE_EXCEEDED naming the stage",
        config: |_| {},
        fault: |s| {
            s.delay.insert(FakeStage::Subgoals, Duration::from_secs(30));
        },
        deadline: Duration::from_millis(1500),
        code: Code::DeadlineExceeded,
        kind: "setup_deadline_exceeded",
        says: &["stage subgoals: the setup deadline ran out"],
        requests: None,
    },
    FaultCase {
        name: "server errors end with UNAVAILABLE after one try and two retries",
        config: |_| {},
        fault: |s| s.outage = Some(Fault::Status(500)),
        deadline: DEADLINE,
        code: Code::Unavailable,
        kind: "vlm_unavailable",
        says: &["stage objects: openai answered HTTP 500 after 3 attempt(s)"],
        requests: Some(3),
    },
    FaultCase {
        name: "rate limits end with UNAVAILABLE",
        config: |_| {},
        fault: |s| {
            s.outage = Some(Fault::Status(429));
            s.retry_after = Some(0);
        },
        deadline: DEADLINE,
        code: Code::Unavailable,
        kind: "vlm_unavailable",
        says: &["HTTP 429 after 3 attempt(s)"],
        requests: None,
    },
    FaultCase {
        name: "connections dropped mid-answer end with UNAVAILABLE",
        config: |_| {},
        fault: |s| s.outage = Some(Fault::CutShort),
        deadline: DEADLINE,
        code: Code::Unavailable,
        kind: "vlm_unavailable",
        says: &["is unreachable after 3 attempt(s)"],
        requests: None,
    },
    FaultCase {
        name: "garbage ends with INTERNAL quoting the answer",
        config: |_| {},
        fault: |s| s.garbage.push(FakeStage::Subgoals),
        deadline: DEADLINE,
        code: Code::Internal,
        kind: "vlm_answer_unusable",
        says: &[
            "stage subgoals: unreadable answer after 2 attempt(s)",
            "answer began: \"I am a teapot. I am a teapot.",
        ],
        requests: None,
    },
    FaultCase {
        name: "a body that is not JSON ends with INTERNAL quoting it",
        config: |_| {},
        fault: |s| s.outage = Some(Fault::NotJson),
        deadline: DEADLINE,
        code: Code::Internal,
        kind: "vlm_answer_unusable",
        says: &["malformed response: not JSON", "502 Bad Gateway"],
        requests: None,
    },
    FaultCase {
        name: "an endless answer is read no further than its cap",
        config: |_| {},
        fault: |s| s.outage = Some(Fault::Huge(300 << 20)),
        deadline: DEADLINE,
        code: Code::Internal,
        kind: "vlm_answer_unusable",
        says: &["the answer is longer than 8388608 bytes; not read further"],
        requests: None,
    },
    FaultCase {
        name: "a refused API key is FAILED_PRECONDITION naming the key, tried once",
        config: |_| {},
        fault: |s| s.outage = Some(Fault::Status(401)),
        deadline: DEADLINE,
        code: Code::FailedPrecondition,
        kind: "vlm_unauthenticated",
        says: &["answered HTTP 401", "check T2REWARD_VLM_API_KEY"],
        requests: Some(1),
    },
    FaultCase {
        name: "an unknown model or path is FAILED_PRECONDITION naming the settings",
        config: |_| {},
        fault: |s| s.outage = Some(Fault::Status(404)),
        deadline: DEADLINE,
        code: Code::FailedPrecondition,
        kind: "vlm_model_not_found",
        says: &["answered HTTP 404", "check vlm.model", "/v1"],
        requests: Some(1),
    },
    FaultCase {
        name: "a prompt over the model's context is FAILED_PRECONDITION saying so",
        config: |_| {},
        fault: |s| s.outage = Some(Fault::ContextOverflow),
        deadline: DEADLINE,
        code: Code::FailedPrecondition,
        kind: "vlm_context_too_long",
        says: &["maximum context length is 4096", "lower vlm.max_tokens"],
        requests: Some(1),
    },
    FaultCase {
        name: "an answer cut at the token limit is asked again with more room, then reported",
        config: |_| {},
        fault: |s| s.outage = Some(Fault::Truncated),
        deadline: DEADLINE,
        code: Code::Internal,
        kind: "vlm_answer_truncated",
        says: &["cut its answer at the token limit (1024 tokens, asked again with 2048)"],
        requests: Some(2),
    },
    FaultCase {
        name: "a wrong number of batched answers ends with INTERNAL quoting it",
        config: |c| c.vlm.vqa_mode = t2reward_vlm::config::VqaMode::Batched,
        fault: |s| s.batched_answers = Some(5),
        deadline: DEADLINE,
        code: Code::Internal,
        kind: "vlm_answer_unusable",
        says: &[
            "stage initial_status",
            "5 numbered answers for 3 subgoals",
            "1. No\\n2. No\\n3. Yes\\n4. No\\n5. No",
        ],
        requests: None,
    },
];

impl FaultCase {
    /// The setup ends as the case says, and the server stays healthy and recovers.
    async fn check(&self) {
        let mut scene = VlmScene::start_with(self.config).await;
        scene.vlm.script(self.fault);
        let message = scene.open_fails(self.deadline, self.code, self.kind).await;
        for part in self.says {
            assert!(
                message.contains(part),
                "{}: {part:?} not in {message}",
                self.name
            );
        }
        if let Some(requests) = self.requests {
            assert_eq!(scene.vlm.requests(), requests, "{}", self.name);
        }
        scene.assert_healthy_after_recovery(Duration::ZERO).await;
    }
}

#[tokio::test]
async fn each_fault_ends_the_setup_with_its_status_and_leaves_the_server_healthy() {
    // One case at a time: the scenes would share this test's one runtime thread, and a
    // setup ended by its deadline must not wait on the others. Every case runs; the
    // failing ones are named.
    let mut failed = Vec::new();
    for case in FAULTS {
        let run = std::panic::AssertUnwindSafe(case.check()).catch_unwind();
        if run.await.is_err() {
            failed.push(case.name);
        }
    }
    assert!(failed.is_empty(), "failed: {failed:?}");
}

#[tokio::test]
async fn a_dropped_connection_that_recovers_on_retry_still_opens_the_episode() {
    let mut scene = VlmScene::start().await;
    scene.vlm.script(|s| {
        s.faults.extend([Fault::CutShort, Fault::Status(503)]);
    });
    let opened = scene.open(DEADLINE).await.unwrap();
    assert_eq!(opened.plan.unwrap().subgoals.len(), 3);
    assert_eq!(scene.vlm.count(FakeStage::Caption), 3);
    scene.assert_healthy_after_recovery(Duration::ZERO).await;
}

#[tokio::test]
async fn credentials_an_upstream_echoes_are_redacted() {
    let vlm = t2reward_fake_vlm::FakeVlm::start().await;
    let url = vlm
        .openai_url()
        .replacen("http://", "http://alice:hunter2@", 1);
    let mut vars = common::fake_vlm_env(&url);
    vars.push(("T2REWARD_VLM_API_KEY", "sk-live-secret-1234".into()));
    let vars: Vec<(&str, &str)> = vars.iter().map(|(k, v)| (*k, v.as_str())).collect();
    let server =
        common::served_binary::ServedBinary::start(env!("CARGO_BIN_EXE_t2reward"), &vars).await;
    let mut scene = VlmScene::over(vlm, server).await;
    scene
        .vlm
        .script(|s| s.outage = Some(Fault::EchoCredentials));
    let message = scene
        .open_fails(DEADLINE, Code::FailedPrecondition, "vlm_request_rejected")
        .await;
    assert!(
        message.contains("rejected request with authorization: "),
        "{message}"
    );
    assert!(message.contains("[redacted]"), "{message}");
    for secret in ["sk-live-secret-1234", "hunter2", "alice"] {
        assert!(!message.contains(secret), "{secret} leaked: {message}");
    }
    scene.server.stop().await;
}

#[tokio::test]
async fn subgoals_that_do_not_match_the_clients_statuses_are_invalid_argument() {
    let mut scene = VlmScene::start().await;
    // The client gives h0 for two subgoals; the VLM writes three.
    let mut request = common::place_same_color_episode();
    request.plan = Some(pb::PlanOverrides {
        initial_status: vec![false, false],
        ..Default::default()
    });
    let status = scene
        .client
        .open_episode(common::with_deadline(request, DEADLINE))
        .await
        .unwrap_err();
    let mismatch = "stage initial_status: 2 initial statuses given for 3 subgoals";
    common::assert_status(&status, Code::InvalidArgument, mismatch);
    scene.assert_healthy_after_recovery(Duration::ZERO).await;
}

#[tokio::test]
async fn more_subgoals_than_the_limit_end_with_internal() {
    let mut scene = VlmScene::start_with(|c| c.limits.max_subgoals = 2).await;
    let message = scene
        .open_fails(DEADLINE, Code::Internal, "vlm_answer_unusable")
        .await;
    assert!(
        message.contains("stage subgoals: unreadable answer after 2 attempt(s)")
            && message.contains("3 subgoals, at most 2"),
        "{message}"
    );
    assert!(
        message.contains("answer began: \"1. The red cube is inside the red bowl."),
        "{message}"
    );
    assert_eq!(
        scene.vlm.count(FakeStage::Status) + scene.vlm.count(FakeStage::Satisfied),
        0,
        "no query was spent on a plan over the limit"
    );
    scene.assert_healthy().await;
    // Back within the limit, the same server plans again.
    scene.vlm.script(|s| s.subgoals.truncate(2));
    let opened = scene.open(DEADLINE).await.unwrap();
    assert_eq!(opened.plan.unwrap().subgoals.len(), 2);
    scene.server.shutdown().await;
}

#[tokio::test]
async fn a_slow_recheck_ends_with_deadline_exceeded_within_the_calls_deadline() {
    let mut scene = VlmScene::start().await;
    let id = scene.open(DEADLINE).await.unwrap().episode_id;
    scene.vlm.script(|s| {
        s.delay.insert(FakeStage::Recheck, Duration::from_secs(30));
    });
    let request = pb::RecheckRequest {
        episode_id: id,
        image: common::png(640, 480),
        detections: Vec::new(),
    };
    let status = scene
        .client
        .recheck(common::with_deadline(request, Duration::from_millis(1500)))
        .await
        .unwrap_err();
    let ran_out = "stage recheck: the setup deadline ran out";
    common::assert_status(&status, Code::DeadlineExceeded, ran_out);
    scene.assert_healthy_after_recovery(Duration::ZERO).await;
}
