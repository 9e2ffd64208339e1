//! Every configured bound on a request, exceeded, is INVALID_ARGUMENT naming the field
//! and the limit, and the episode (if any) is left as it was.

use crate::common;

use t2reward_proto::v1 as pb;
use tonic::Code;

#[tokio::test]
async fn each_limit_names_its_field() {
    let server = common::start_with(|c| {
        c.limits.max_detections_per_frame = 2;
        c.limits.max_frames_per_request = 3;
        c.limits.max_task_bytes = 40;
        c.limits.max_label_bytes = 12;
        // The episodes' declared 640x480 fits; an image one column wider does not.
        c.limits.max_image_pixels = 640 * 480;
        c.limits.max_objects = 3;
        c.limits.max_affordance_bytes = 200;
        c.limits.max_request_labels = 1;
    })
    .await;
    let mut client = common::client(&server).await;
    let mut expect = async |request: pb::OpenEpisodeRequest, prefix: &str| {
        let status = client.open_episode(request).await.unwrap_err();
        common::assert_status_starts(&status, Code::InvalidArgument, prefix);
    };

    let base = common::inside_episode(1);
    expect(
        pb::OpenEpisodeRequest {
            task: "x".repeat(41),
            ..base.clone()
        },
        "task: is 41 bytes long, at most 40 allowed",
    )
    .await;
    expect(
        pb::OpenEpisodeRequest {
            image: common::png(641, 480),
            ..base.clone()
        },
        "image: is 641x480 = 307680 pixels, at most 307200 allowed",
    )
    .await;
    let mut labels = base.clone();
    labels.labels.insert("env".into(), "a".into());
    labels.labels.insert("actor".into(), "b".into());
    expect(labels, "labels: has 2 entries, at most 1 allowed").await;
    let mut objects = base.clone();
    objects
        .plan
        .as_mut()
        .unwrap()
        .objects
        .extend(["a".to_owned(), "b".to_owned()]);
    expect(objects, "plan.objects: has 4 entries, at most 3 allowed").await;
    let mut long_label = base.clone();
    long_label.plan.as_mut().unwrap().objects[0] = "a very long label".into();
    expect(
        long_label,
        "plan.objects[0]: is 17 bytes long, at most 12 allowed",
    )
    .await;
    let mut program = base.clone();
    program.plan.as_mut().unwrap().affordances[0].push_str(&"#".repeat(200));
    expect(program, "plan.affordances[0]: is").await;
    let mut crowded = base.clone();
    crowded.initial_detections.push(common::detection(
        "red cube",
        common::bbox(1.0, 1.0, 2.0, 2.0),
    ));
    expect(
        crowded,
        "initial_detections: has 3 entries, at most 2 allowed",
    )
    .await;

    // Per frame and per call.
    let id = common::open(&mut client, base).await.episode_id;
    let frame_of = |detections| pb::Frame {
        index: 1,
        detections,
        decision: false,
    };
    let unit_box = common::bbox(1.0, 1.0, 2.0, 2.0);
    let too_many = frame_of(vec![common::detection("red cube", unit_box); 3]);
    let status = common::push(&mut client, &id, vec![too_many])
        .await
        .unwrap_err();
    assert_eq!(status.code(), Code::InvalidArgument);
    assert_eq!(
        status.message(),
        "frame 1: detections: has 3 detections, at most 2 allowed"
    );
    let long = frame_of(vec![common::detection(&"x".repeat(13), unit_box)]);
    let status = common::push(&mut client, &id, vec![long])
        .await
        .unwrap_err();
    assert_eq!(
        status.message(),
        "frame 1: detections[0].label: is 13 bytes long, at most 12 allowed"
    );
    let frames: Vec<pb::Frame> = (0..4).map(common::moving_frame).collect();
    let status = common::push(&mut client, &id, frames).await.unwrap_err();
    assert_eq!(status.message(), "frames: has 4 entries, at most 3 allowed");

    let state = common::episode_state(&mut client, &id).await;
    assert_eq!(
        state.counters.unwrap().frames,
        0,
        "nothing over a limit was applied"
    );
    server.shutdown().await;
}

#[tokio::test]
async fn an_image_over_the_byte_limit_is_refused() {
    let server = common::start_with(|c| c.limits.max_image_bytes = 100).await;
    let mut client = common::client(&server).await;
    let image = common::png(64, 64);
    assert!(image.len() > 100);
    let request = pb::OpenEpisodeRequest {
        image: image.clone(),
        ..common::inside_episode(1)
    };
    let status = client.open_episode(request).await.unwrap_err();
    assert_eq!(status.code(), Code::InvalidArgument);
    assert_eq!(
        status.message(),
        format!("image: is {} bytes, at most 100 allowed", image.len())
    );
    server.shutdown().await;
}
