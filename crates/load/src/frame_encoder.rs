//! `StreamFramesRequest` and `StepBatchRequest` messages written straight into bytes.
//!
//! Building a `pb::Frame` per message would clone every detection's label and box and
//! then encode them again, thousands of times a second for the same few boxes; that
//! client work competes for the cores with the server being measured. So each cycle
//! step's detections are encoded once, and a message is assembled from the frame index,
//! that block and the decision flag: the same bytes prost writes for the typed message
//! (the tests check this). A StepBatch entry (`EpisodeFrame`) has the field numbers of
//! a `StreamFramesRequest`, so a batch is those messages, each wrapped as an entry.

use bytes::{BufMut, Bytes, BytesMut};
use prost::Message;
use prost::encoding::{WireType, encode_key, encode_varint, encoded_len_varint, key_len};
use t2reward_proto::v1 as pb;

use crate::scene::TabletopScene;

// Field numbers of reward.proto.
const REQUEST_EPISODE_ID: u32 = 1;
const REQUEST_FRAME: u32 = 2;
const FRAME_INDEX: u32 = 1;
const FRAME_DECISION: u32 = 3;
const BATCH_FRAMES: u32 = 1;

/// Encodes the frames of one scene; shared by every episode.
#[derive(Debug, Clone)]
pub struct FrameEncoder {
    /// Per cycle step: the `Frame.detections` field, every entry with its key and
    /// length, exactly as it appears inside an encoded `Frame`.
    detections: Vec<Bytes>,
}

impl FrameEncoder {
    pub fn new(scene: &TabletopScene) -> Self {
        Self::encode(scene.steps().iter().cloned())
    }

    /// The same frames with every detection naming its object by `label_index`, its
    /// position in the plan's objects, as batched clients do.
    pub fn with_label_indices(scene: &TabletopScene) -> Self {
        let objects = scene.objects();
        Self::encode(scene.steps().iter().map(|step| {
            step.iter()
                .map(|d| pb::Detection {
                    label_index: objects
                        .iter()
                        .position(|o| *o == d.label)
                        .and_then(|i| u32::try_from(i).ok()),
                    label: String::new(),
                    ..d.clone()
                })
                .collect()
        }))
    }

    fn encode(steps: impl Iterator<Item = Vec<pb::Detection>>) -> Self {
        let detections = steps
            .map(|step| {
                // A Frame with only detections: index 0 and decision false are
                // proto3 defaults and are not written.
                let frame = pb::Frame {
                    index: 0,
                    detections: step,
                    decision: false,
                };
                Bytes::from(frame.encode_to_vec())
            })
            .collect();
        Self { detections }
    }

    /// Steps in the cycle.
    pub fn steps(&self) -> usize {
        self.detections.len()
    }

    /// The message carrying frame `index` with the detections of cycle step
    /// `index % steps`, flagged as a decision or not; `episode_id` goes in the stream's
    /// first message.
    pub fn message(&self, index: u64, decision: bool, episode_id: Option<&str>) -> Bytes {
        let detections = &self.detections[(index % self.detections.len() as u64) as usize];
        let frame_len = index_len(index) + detections.len() + decision_len(decision);
        let episode_id = episode_id.filter(|id| !id.is_empty());
        let id_len = episode_id.map_or(0, |id| {
            key_len(REQUEST_EPISODE_ID) + encoded_len_varint(id.len() as u64) + id.len()
        });
        let total =
            id_len + key_len(REQUEST_FRAME) + encoded_len_varint(frame_len as u64) + frame_len;
        let mut out = BytesMut::with_capacity(total);
        if let Some(id) = episode_id {
            encode_key(REQUEST_EPISODE_ID, WireType::LengthDelimited, &mut out);
            encode_varint(id.len() as u64, &mut out);
            out.put_slice(id.as_bytes());
        }
        encode_key(REQUEST_FRAME, WireType::LengthDelimited, &mut out);
        encode_varint(frame_len as u64, &mut out);
        if index != 0 {
            encode_key(FRAME_INDEX, WireType::Varint, &mut out);
            encode_varint(index, &mut out);
        }
        out.put_slice(detections);
        if decision {
            encode_key(FRAME_DECISION, WireType::Varint, &mut out);
            encode_varint(1, &mut out);
        }
        out.freeze()
    }
}

impl FrameEncoder {
    /// A StepBatchRequest of one entry per `(episode, index, decision)`.
    pub fn batch<'a>(&self, entries: impl Iterator<Item = (&'a str, u64, bool)>) -> Bytes {
        let mut out = BytesMut::new();
        for (episode, index, decision) in entries {
            let entry = self.message(index, decision, Some(episode));
            encode_key(BATCH_FRAMES, WireType::LengthDelimited, &mut out);
            encode_varint(entry.len() as u64, &mut out);
            out.put_slice(&entry);
        }
        out.freeze()
    }
}

fn index_len(index: u64) -> usize {
    if index == 0 {
        0
    } else {
        key_len(FRAME_INDEX) + encoded_len_varint(index)
    }
}

fn decision_len(decision: bool) -> usize {
    if decision {
        key_len(FRAME_DECISION) + 1
    } else {
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn typed(scene: &TabletopScene, index: u64, decision: bool, id: &str) -> Vec<u8> {
        pb::StreamFramesRequest {
            episode_id: id.into(),
            frame: Some(pb::Frame {
                index,
                detections: scene.detections(index as usize).to_vec(),
                decision,
            }),
        }
        .encode_to_vec()
    }

    #[test]
    fn writes_the_bytes_prost_writes_for_the_typed_message() {
        let scene = TabletopScene::new(4).unwrap();
        let encoder = FrameEncoder::new(&scene);
        let id = "0123456789abcdef0123456789abcdef";
        for (index, decision, first) in [
            (1, true, true),
            (2, false, false),
            (79, true, false),
            (80, false, false),
            (300_000, true, false),
            (0, false, true),
        ] {
            let ours = encoder.message(index, decision, first.then_some(id));
            let theirs = typed(&scene, index, decision, if first { id } else { "" });
            assert_eq!(ours.as_ref(), theirs.as_slice(), "index {index}");
        }
    }

    #[test]
    fn a_batch_is_the_typed_step_batch_with_objects_by_index() {
        let scene = TabletopScene::new(3).unwrap();
        let encoder = FrameEncoder::with_label_indices(&scene);
        let ids = ["a".repeat(32), "b".repeat(32)];
        let bytes =
            encoder.batch([(ids[0].as_str(), 5, true), (ids[1].as_str(), 6, false)].into_iter());
        let request = pb::StepBatchRequest::decode(bytes).unwrap();
        assert_eq!(request.frames.len(), 2);
        let objects = scene.objects();
        for (entry, (id, index, decision)) in request
            .frames
            .iter()
            .zip([(&ids[0], 5, true), (&ids[1], 6, false)])
        {
            assert_eq!(&entry.episode_id, id);
            let frame = entry.frame.as_ref().unwrap();
            assert_eq!((frame.index, frame.decision), (index, decision));
            let named: Vec<&str> = frame
                .detections
                .iter()
                .map(|d| {
                    assert!(d.label.is_empty());
                    objects[d.label_index.unwrap() as usize].as_str()
                })
                .collect();
            let expected: Vec<&str> = scene
                .detections(index as usize)
                .iter()
                .map(|d| d.label.as_str())
                .collect();
            assert_eq!(named, expected);
        }
    }

    #[test]
    fn decodes_back_to_the_scene_step() {
        let scene = TabletopScene::new(8).unwrap();
        let encoder = FrameEncoder::new(&scene);
        assert_eq!(encoder.steps(), TabletopScene::CYCLE);
        let bytes = encoder.message(83, true, None);
        let request = pb::StreamFramesRequest::decode(bytes).unwrap();
        assert!(request.episode_id.is_empty());
        let frame = request.frame.unwrap();
        assert_eq!((frame.index, frame.decision), (83, true));
        assert_eq!(frame.detections, scene.detections(3));
    }
}
