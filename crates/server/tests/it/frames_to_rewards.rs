//! End to end through the real server: an episode with a client-given plan, 60
//! streamed frames in which the cube moves into the bowl, rewards at exactly the
//! flagged frames, and `done` once the filter is sure the cube is in.

use crate::common;

use t2reward_proto::v1 as pb;

#[tokio::test]
async fn a_cube_moving_into_the_bowl_earns_its_reward() {
    let server = common::start().await;
    let mut client = common::client(&server).await;
    let mut request = common::inside_episode(11);
    // The trace is off by default; this test reads it.
    request.filter.as_mut().unwrap().trace_length = Some(100);
    let opened = common::open(&mut client, request).await;
    assert_eq!(opened.episode_id.len(), 32);
    let plan = opened.plan.unwrap();
    assert_eq!(plan.subgoals.len(), 1);
    assert!(!plan.subgoals[0].initially_satisfied);
    let setup = opened.setup.unwrap();
    assert_eq!(setup.queries, 0, "every stage was overridden");
    assert_eq!(opened.filter.unwrap().seed, Some(11));

    let id = opened.episode_id.clone();
    // The first frame's detections settle h0 before any frame is streamed.
    let settled = common::episode_state(&mut client, &id).await.h_hat[0];
    assert!(settled < 0.2, "the cube starts outside the bowl: {settled}");
    let requests = common::moving_frame_requests(&id, 60);
    let received = common::stream_all(&mut client, requests).await;
    let indices: Vec<u64> = received.iter().map(|u| u.frame_index).collect();
    assert_eq!(
        indices,
        (0..60).filter(|i| i % 5 == 4).collect::<Vec<_>>(),
        "one reward per flagged frame"
    );
    assert_eq!(received.last().unwrap().decision, 12);

    // Outside the bowl for the first frames: nothing to reward yet.
    assert!(received[0].h_hat[0] < 0.5, "{:?}", received[0]);
    assert!(!received[0].done);
    let last = received.last().unwrap();
    assert!(last.h_hat[0] > 0.9, "{last:?}");
    assert!(last.done);
    // Signed rewards telescope: their sum is the change of h_hat since the settled
    // start, so nothing is paid for what the first frame already showed.
    let total: f64 = received.iter().map(|u| u.reward).sum();
    assert!(
        (total - (last.h_hat[0] - settled)).abs() < 1e-9,
        "total {total}, h_hat {}, settled {settled}",
        last.h_hat[0]
    );
    for u in &received {
        assert_eq!(u.delta.len(), 1);
        assert!(
            (u.reward - u.delta[0]).abs() < 1e-12,
            "one subgoal of weight 1: reward = delta"
        );
    }

    let state = client
        .get_episode(pb::GetEpisodeRequest {
            include_trace: true,
            ..common::get_request(&id)
        })
        .await
        .unwrap()
        .into_inner();
    let counters = state.counters.unwrap();
    assert_eq!(
        (
            counters.frames,
            counters.decisions,
            counters.last_frame_index
        ),
        (60, 12, 59)
    );
    assert_eq!(state.trace.len(), 60);
    assert_eq!(
        state.trace.iter().filter(|r| r.reward.is_some()).count(),
        12
    );
    assert!((state.trace[59].h_hat[0] - last.h_hat[0]).abs() < 1e-6);
    // The last frame's evidence: the cube's centre is in the satisfied region.
    let evidence = &state.last_evidence[0];
    assert!(evidence.observed);
    assert_eq!(evidence.d1, 0.0);
    assert!(evidence.d0 > 0.02, "{evidence:?}");

    let summary = common::close_summary(&mut client, &id).await;
    assert_eq!((summary.frames, summary.decisions), (60, 12));
    assert!(summary.done);
    assert!((summary.total_reward - total).abs() < 1e-9);
    server.shutdown().await;
}

#[tokio::test]
async fn the_same_seed_and_frames_give_the_same_rewards() {
    let server = common::start().await;
    let mut client = common::client(&server).await;
    let mut runs = Vec::new();
    for _ in 0..2 {
        let id = common::open_inside(&mut client, 7).await;
        let frames: Vec<pb::Frame> = (0..30).map(common::moving_frame).collect();
        let reply = common::push(&mut client, &id, frames).await.unwrap();
        runs.push(
            reply
                .updates
                .iter()
                .map(|u| u.reward.to_bits())
                .collect::<Vec<_>>(),
        );
    }
    assert_eq!(runs[0], runs[1]);
    assert_eq!(runs[0].len(), 6);
    server.shutdown().await;
}

#[tokio::test]
async fn the_default_filter_is_switching_and_the_papers_is_one_setting_away() {
    let server = common::start().await;
    let mut client = common::client(&server).await;
    let default = common::open(&mut client, common::inside_episode(3))
        .await
        .filter
        .unwrap();
    assert_eq!(default.motion, pb::MotionModel::Switching as i32);
    assert_eq!(default.likelihood, pb::LikelihoodModel::Calibrated as i32);
    assert_eq!(default.beta, Some(0.01));

    let mut request = common::inside_episode(3);
    request.filter.as_mut().unwrap().motion = pb::MotionModel::Paper as i32;
    let opened = common::open(&mut client, request).await;
    let paper = opened.filter.unwrap();
    assert_eq!(paper.motion, pb::MotionModel::Paper as i32);
    assert_eq!(paper.likelihood, pb::LikelihoodModel::Paper as i32);
    assert_eq!(paper.beta, Some(0.04));
    // Algorithm 1 takes h0 as given: the initial detections do not move it.
    let state = common::episode_state(&mut client, &opened.episode_id).await;
    assert_eq!(state.h_hat, vec![0.0]);
}

#[tokio::test]
async fn a_wrong_h0_is_settled_on_the_initial_detections_and_earns_nothing() {
    let server = common::start().await;
    let mut client = common::client(&server).await;
    // h0 says the cube is in the bowl; the first frame's boxes show it outside.
    let mut request = common::inside_episode(5);
    request.plan.as_mut().unwrap().initial_status = vec![true];
    let opened = common::open(&mut client, request).await;
    assert!(opened.plan.unwrap().subgoals[0].initially_satisfied);
    let state = common::episode_state(&mut client, &opened.episode_id).await;
    assert!(state.h_hat[0] < 0.2, "settled: {:?}", state.h_hat);

    // The first decision, with the cube still outside, pays about nothing.
    let requests = common::moving_frame_requests(&opened.episode_id, 5);
    let first = &common::stream_all(&mut client, requests).await[0];
    assert!(first.h_hat[0] < 0.5, "{first:?}");
    assert!(first.reward.abs() < 0.2, "{first:?}");
}
