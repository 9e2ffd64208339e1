//! The gRPC codec of the frame and batch streams: requests go out as the bytes
//! [`FrameEncoder`](crate::frame_encoder::FrameEncoder) made, replies are decoded as
//! `RewardUpdate`s or `StepBatchResponse`s.

use std::marker::PhantomData;

use bytes::{BufMut, Bytes};
use prost::Message;
use t2reward_proto::v1 as pb;
use tonic::Status;
use tonic::codec::{Codec, DecodeBuf, Decoder, EncodeBuf, Encoder};

/// `Bytes` out, `D` in: requests go out as already encoded, replies are decoded.
#[derive(Debug, Clone, Copy, Default)]
pub struct EncodedCodec<D>(PhantomData<D>);

/// The frame stream's codec: `RewardUpdate`s back.
pub type EncodedFrameCodec = EncodedCodec<pb::RewardUpdate>;
/// The batch stream's codec: `StepBatchResponse`s back.
pub type EncodedBatchCodec = EncodedCodec<pb::StepBatchResponse>;

/// Writes an already encoded message as it is.
#[derive(Debug, Clone, Copy, Default)]
pub struct EncodedEncoder;

/// Decodes one `D` per message.
#[derive(Debug, Clone, Copy, Default)]
pub struct ReplyDecoder<D>(PhantomData<D>);

impl<D: Message + Default + Send + 'static> Codec for EncodedCodec<D> {
    type Encode = Bytes;
    type Decode = D;
    type Encoder = EncodedEncoder;
    type Decoder = ReplyDecoder<D>;

    fn encoder(&mut self) -> Self::Encoder {
        EncodedEncoder
    }

    fn decoder(&mut self) -> Self::Decoder {
        ReplyDecoder(PhantomData)
    }
}

impl Encoder for EncodedEncoder {
    type Item = Bytes;
    type Error = Status;

    fn encode(&mut self, item: Bytes, dst: &mut EncodeBuf<'_>) -> Result<(), Status> {
        dst.put(item);
        Ok(())
    }
}

impl<D: Message + Default> Decoder for ReplyDecoder<D> {
    type Item = D;
    type Error = Status;

    fn decode(&mut self, src: &mut DecodeBuf<'_>) -> Result<Option<D>, Status> {
        D::decode(src)
            .map(Some)
            .map_err(|e| Status::internal(format!("undecodable reply: {e}")))
    }
}
