//! Bad frames are INVALID_ARGUMENT naming the frame index and the field, and change
//! nothing: the episode goes on as if the frame had not been sent.

use crate::common;

use t2reward_proto::v1 as pb;
use tonic::Code;

fn frame_with(index: u64, d: pb::Detection) -> pb::Frame {
    pb::Frame {
        index,
        detections: vec![d],
        decision: true,
    }
}

#[tokio::test]
async fn every_bad_frame_is_rejected_with_its_field() {
    let server = common::start().await;
    let mut client = common::client(&server).await;
    let id = common::open_inside(&mut client, 3).await;
    let good = common::push(&mut client, &id, vec![common::moving_frame(10)])
        .await
        .unwrap();
    let before = good.h_hat.clone();

    let cube = |b| common::detection("red cube", b);
    let cases: Vec<(pb::Frame, &str)> = vec![
        (
            frame_with(11, cube(common::bbox(f32::NAN, 1.0, 2.0, 3.0))),
            "frame 11: detections[0].box.x1: must be finite, got NaN",
        ),
        (
            frame_with(11, cube(common::bbox(1.0, 1.0, 2.0, f32::INFINITY))),
            "frame 11: detections[0].box.y2: must be finite, got inf",
        ),
        (
            frame_with(11, cube(common::bbox(50.0, 10.0, 40.0, 20.0))),
            "frame 11: detections[0].box: corners must satisfy x1 < x2 and y1 < y2",
        ),
        (
            frame_with(11, cube(common::bbox(5000.0, 10.0, 5040.0, 20.0))),
            "frame 11: detections[0].box: (5000, 10, 5040, 20) reaches far outside the 640x480 image",
        ),
        (
            // Overlapping the image is not enough: every corner must be near it.
            frame_with(11, cube(common::bbox(-1e30, 10.0, 100.0, 20.0))),
            "frame 11: detections[0].box: (-1000000015047466200000000000000, 10, 100, 20) reaches far outside the 640x480 image",
        ),
        (
            frame_with(11, cube(common::bbox(10.0, 10.0, 100.0, f32::MAX))),
            "frame 11: detections[0].box: (10, 10, 100, 340282346638528860000000000000000000000) reaches far outside the 640x480 image",
        ),
        (
            frame_with(11, common::detection(" ", common::bbox(1.0, 1.0, 2.0, 2.0))),
            "frame 11: detections[0].label: must not be empty",
        ),
        (
            frame_with(
                11,
                pb::Detection {
                    label: "red cube".into(),
                    r#box: None,
                    score: 1.0,
                    label_index: None,
                },
            ),
            "frame 11: detections[0].box: missing",
        ),
        (
            frame_with(
                11,
                pb::Detection {
                    score: 1.5,
                    ..cube(common::bbox(1.0, 1.0, 2.0, 2.0))
                },
            ),
            "frame 11: detections[0].score: must be in [0, 1], got 1.5",
        ),
        (
            frame_with(10, cube(common::bbox(1.0, 1.0, 2.0, 2.0))),
            "frame 10: index: must be greater than the previous frame's index 10",
        ),
        (
            frame_with(3, cube(common::bbox(1.0, 1.0, 2.0, 2.0))),
            "frame 3: index: must be greater than the previous frame's index 10",
        ),
    ];
    for (frame, expected) in cases {
        let status = common::push(&mut client, &id, vec![frame])
            .await
            .unwrap_err();
        common::assert_status_starts(&status, Code::InvalidArgument, expected);
        assert_eq!(
            common::error_kind(&status),
            Some("invalid_frame"),
            "{expected}"
        );
    }

    let state = common::episode_state(&mut client, &id).await;
    assert_eq!(
        state.counters.unwrap().frames,
        1,
        "no rejected frame was applied"
    );
    assert_eq!(state.h_hat, before);

    // A batch stops at its first bad frame; the frames before it stay applied.
    let batch = vec![
        common::moving_frame(11),
        frame_with(12, cube(common::bbox(9.0, 9.0, 1.0, 1.0))),
        common::moving_frame(13),
    ];
    let status = common::push(&mut client, &id, batch).await.unwrap_err();
    common::assert_status_starts(&status, Code::InvalidArgument, "frame 12:");
    let state = common::episode_state(&mut client, &id).await;
    assert_eq!(state.counters.unwrap().last_frame_index, 11);

    // On a stream, the bad frame ends the stream; the episode stays usable.
    let requests = vec![
        pb::StreamFramesRequest {
            episode_id: id.clone(),
            frame: Some(common::moving_frame(20)),
        },
        pb::StreamFramesRequest {
            episode_id: String::new(),
            frame: Some(frame_with(21, cube(common::bbox(f32::NAN, 0.0, 1.0, 1.0)))),
        },
    ];
    let call = client.stream_frames(tokio_stream::iter(requests)).await;
    let status = common::stream_error(call).await;
    common::assert_status_starts(
        &status,
        Code::InvalidArgument,
        "frame 21: detections[0].box.x1",
    );
    let reply = common::push(&mut client, &id, vec![common::moving_frame(21)])
        .await
        .unwrap();
    assert_eq!(reply.frames_seen, 4);
    server.shutdown().await;
}

#[tokio::test]
async fn a_stream_must_name_one_episode_and_carry_frames() {
    let server = common::start().await;
    let mut client = common::client(&server).await;
    let id = common::open_inside(&mut client, 4).await;
    let other = common::open_inside(&mut client, 5).await;
    let message = |episode_id: &str, frame: Option<pb::Frame>| pb::StreamFramesRequest {
        episode_id: episode_id.to_owned(),
        frame,
    };

    let cases = [
        (
            vec![message("", Some(common::moving_frame(0)))],
            "first message of a stream must name the episode",
        ),
        (
            vec![
                message(&id, Some(common::moving_frame(0))),
                message(&other, Some(common::moving_frame(1))),
            ],
            "a stream serves one episode",
        ),
        (vec![message(&id, None)], "each message must carry a frame"),
    ];
    for (requests, expected) in cases {
        let call = client.stream_frames(tokio_stream::iter(requests)).await;
        let status = common::stream_error(call).await;
        common::assert_status(&status, Code::InvalidArgument, expected);
    }
    server.shutdown().await;
}
