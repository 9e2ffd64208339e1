//! StepBatch and OpenEpisodes, the vectorised actor's path: one message per vector
//! step, results in order, and each entry failing on its own.

use crate::common;

use t2reward_proto::v1 as pb;
use tokio_stream::StreamExt as _;
use tonic::Code;
use tonic::transport::Channel;

type Client = pb::reward_service_client::RewardServiceClient<Channel>;

/// `frame` with its labels replaced by their index in the inside episode's objects.
fn by_index(mut frame: pb::Frame) -> pb::Frame {
    for d in &mut frame.detections {
        let index = match d.label.as_str() {
            "red cube" => 0,
            "red bowl" => 1,
            other => panic!("unexpected label {other}"),
        };
        d.label.clear();
        d.label_index = Some(index);
    }
    frame
}

async fn open_many(
    client: &mut Client,
    episodes: Vec<pb::OpenEpisodeRequest>,
) -> Vec<pb::OpenResult> {
    client
        .open_episodes(pb::OpenEpisodesRequest { episodes })
        .await
        .unwrap()
        .into_inner()
        .results
}

fn entry(id: &str, frame: pb::Frame) -> pb::EpisodeFrame {
    pb::EpisodeFrame {
        episode_id: id.to_owned(),
        frame: Some(frame),
    }
}

/// Sends `batches` on one StepBatch stream and collects every reply, then the status
/// the stream ended with.
async fn step_batches(
    client: &mut Client,
    batches: Vec<Vec<pb::EpisodeFrame>>,
) -> (Vec<pb::StepBatchResponse>, Result<(), tonic::Status>) {
    let requests = tokio_stream::iter(
        batches
            .into_iter()
            .map(|frames| pb::StepBatchRequest { frames }),
    );
    let mut replies = client.step_batch(requests).await.unwrap().into_inner();
    let mut got = Vec::new();
    loop {
        match replies.next().await {
            None => return (got, Ok(())),
            Some(Ok(reply)) => got.push(reply),
            Some(Err(status)) => return (got, Err(status)),
        }
    }
}

#[tokio::test]
async fn a_batched_vector_earns_what_single_streams_earn() {
    let server = common::start().await;
    let mut client = common::client(&server).await;
    // Three sub-envs opened in one call, the same seed as a single-stream reference.
    let results = open_many(
        &mut client,
        (0..3).map(|_| common::inside_episode(11)).collect(),
    )
    .await;
    assert_eq!(results.len(), 3);
    let ids: Vec<String> = results
        .iter()
        .map(|r| {
            assert!(r.error.is_none(), "{r:?}");
            r.episode.as_ref().unwrap().episode_id.clone()
        })
        .collect();
    let reference = common::open(&mut client, common::inside_episode(11)).await;
    let expected = common::stream_all(
        &mut client,
        common::moving_frame_requests(&reference.episode_id, 60),
    )
    .await;

    // One message per vector step; the third sub-env names its objects by index.
    let batches = (0..60)
        .map(|i| {
            vec![
                entry(&ids[0], common::moving_frame(i)),
                entry(&ids[1], common::moving_frame(i)),
                entry(&ids[2], by_index(common::moving_frame(i))),
            ]
        })
        .collect();
    let (replies, end) = step_batches(&mut client, batches).await;
    end.unwrap();
    assert_eq!(replies.len(), 60, "one reply per message");
    for (env, id) in ids.iter().enumerate() {
        let updates: Vec<&pb::RewardUpdate> = replies
            .iter()
            .map(|reply| {
                assert_eq!(reply.results.len(), 3);
                let result = &reply.results[env];
                assert_eq!(&result.episode_id, id, "results come in request order");
                assert!(result.error.is_none(), "{result:?}");
                result
            })
            .filter_map(|result| result.update.as_ref())
            .collect();
        assert_eq!(
            updates.len(),
            expected.len(),
            "updates at the decision frames only"
        );
        for (got, want) in updates.iter().zip(&expected) {
            assert_eq!(*got, want, "sub-env {env}: the same rewards as a stream");
        }
    }
    let state = common::episode_state(&mut client, &ids[2]).await;
    assert_eq!(
        state.counters.unwrap().unknown_labels,
        0,
        "indices resolve to the plan's objects"
    );
    assert!(state.trace_off, "the trace is off by default");
}

#[tokio::test]
async fn one_bad_entry_fails_alone_and_the_stream_goes_on() {
    let server = common::start().await;
    let mut client = common::client(&server).await;
    let a = common::open(&mut client, common::inside_episode(3))
        .await
        .episode_id;
    let b = common::open(&mut client, common::inside_episode(4))
        .await
        .episode_id;
    let closed = common::open(&mut client, common::inside_episode(5))
        .await
        .episode_id;
    client
        .close_episode(pb::CloseEpisodeRequest {
            episode_id: closed.clone(),
        })
        .await
        .unwrap();

    let mut nan = common::moving_frame(1);
    nan.detections[0].r#box = Some(common::bbox(1.0, f32::NAN, 2.0, 3.0));
    let mut beyond = common::moving_frame(1);
    beyond.detections[1].label.clear();
    beyond.detections[1].label_index = Some(2);
    let first = vec![
        entry(&a, common::moving_frame(0)),
        entry(&"0".repeat(32), common::moving_frame(0)),
        entry(&b, nan),
        entry(&closed, common::moving_frame(0)),
        entry(&b, beyond),
        pb::EpisodeFrame {
            episode_id: b.clone(),
            frame: None,
        },
        // Entries of one episode apply in order: frame 0 then a repeat of it.
        entry(&b, common::moving_frame(0)),
        entry(&b, common::moving_frame(0)),
        entry("not an id", common::moving_frame(0)),
    ];
    let second = vec![
        entry(&a, common::moving_frame(1)),
        entry(&b, common::moving_frame(1)),
    ];
    let (replies, end) = step_batches(&mut client, vec![first, second]).await;
    end.unwrap();
    assert_eq!(replies.len(), 2);
    let outcome = |r: &pb::StepResult| {
        r.error
            .as_ref()
            .map(|e| (Code::from_i32(e.code), e.kind.clone(), e.message.clone()))
    };
    let results: Vec<_> = replies[0].results.iter().map(outcome).collect();
    assert_eq!(results.len(), 9);
    assert_eq!(results[0], None);
    let expect = |i: usize, code: Code, kind: &str, says: &str| {
        let (got_code, got_kind, message) = results[i]
            .clone()
            .unwrap_or_else(|| panic!("entry {i} passed"));
        assert_eq!(
            (got_code, got_kind.as_str()),
            (code, kind),
            "entry {i}: {message}"
        );
        assert!(message.contains(says), "entry {i}: {message}");
    };
    expect(1, Code::NotFound, "episode_not_found", "episode");
    expect(
        2,
        Code::InvalidArgument,
        "invalid_frame",
        "detections[0].box.y1: must be finite",
    );
    expect(3, Code::NotFound, "episode_closed", "closed");
    expect(
        4,
        Code::InvalidArgument,
        "invalid_frame",
        "detections[1].label_index: is 2",
    );
    expect(5, Code::InvalidArgument, "invalid_argument", "frame");
    assert_eq!(results[6], None);
    expect(7, Code::InvalidArgument, "invalid_frame", "index");
    expect(8, Code::InvalidArgument, "invalid_argument", "episode_id");
    assert!(
        replies[1].results.iter().all(|r| r.error.is_none()),
        "{:?}",
        replies[1]
    );
    // Failed entries left their episode as it was: b saw frames 0 and 1 only.
    let state = common::episode_state(&mut client, &b).await;
    let counters = state.counters.unwrap();
    assert_eq!((counters.frames, counters.last_frame_index), (2, 1));
}

#[tokio::test]
async fn a_batch_over_the_limit_ends_its_stream_with_invalid_argument() {
    let server = common::start_with(|config| config.limits.max_frames_per_request = 2).await;
    let mut client = common::client(&server).await;
    let a = common::open(&mut client, common::inside_episode(3))
        .await
        .episode_id;
    let ok = vec![entry(&a, common::moving_frame(0))];
    let too_many = (1..4).map(|i| entry(&a, common::moving_frame(i))).collect();
    let (replies, end) = step_batches(&mut client, vec![ok, too_many]).await;
    assert_eq!(replies.len(), 1, "the batch before it was answered");
    let status = end.unwrap_err();
    assert_eq!(status.code(), Code::InvalidArgument);
    assert!(status.message().contains("frames"), "{}", status.message());
    assert!(
        status.message().contains("at most 2"),
        "{}",
        status.message()
    );
}

#[tokio::test]
async fn open_episodes_fails_entries_on_their_own_and_bounds_the_call() {
    let server = common::start_with(|config| config.limits.max_open_per_request = 3).await;
    let mut client = common::client(&server).await;
    let mut bad = common::inside_episode(1);
    bad.task.clear();
    let mut alpha = common::inside_episode(2);
    alpha.filter.as_mut().unwrap().alpha = Some(1.5);
    let results = open_many(&mut client, vec![common::inside_episode(0), bad, alpha]).await;
    assert!(results[0].episode.is_some() && results[0].error.is_none());
    for (i, says) in [(1, "task"), (2, "filter.alpha")] {
        let error = results[i].error.as_ref().unwrap();
        assert!(results[i].episode.is_none());
        assert_eq!(Code::from_i32(error.code), Code::InvalidArgument);
        assert_eq!(error.kind, "invalid_argument");
        assert!(error.message.contains(says), "{}", error.message);
    }
    let status = client
        .open_episodes(pb::OpenEpisodesRequest {
            episodes: (0..4).map(common::inside_episode).collect(),
        })
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::InvalidArgument);
    assert!(
        status.message().contains("episodes"),
        "{}",
        status.message()
    );
    // Nothing of the refused call was opened: only the first call's one episode.
    let state = common::episode_state(
        &mut client,
        &results[0].episode.as_ref().unwrap().episode_id,
    )
    .await;
    assert_eq!(state.counters.unwrap().frames, 0);
}

#[tokio::test]
async fn initial_detections_name_their_objects_by_label() {
    let server = common::start().await;
    let mut client = common::client(&server).await;
    let mut request = common::inside_episode(0);
    request.initial_detections[0].label.clear();
    request.initial_detections[0].label_index = Some(0);
    let status = client.open_episode(request).await.unwrap_err();
    assert_eq!(status.code(), Code::InvalidArgument);
    assert!(
        status
            .message()
            .contains("initial_detections[0].label_index"),
        "{}",
        status.message()
    );
}
