//! The one boundary where RewardService calls are accounted: a tower layer around the
//! whole gRPC router that records `t2reward_rpc_duration_seconds{method, code}` for
//! every call, the ones authentication refuses included, so no handler times itself.
//!
//! A call's code is its `grpc-status`: in the response headers when the call failed
//! before any message (a trailers-only response), else in the trailers at the end of
//! the body, which for StreamFrames is the end of the stream. A body dropped before its
//! trailers (the client went away) counts as CANCELLED. Calls to other services
//! (health, reflection) pass through uncounted, which keeps the label set bounded.
//!
//! A unary request that tonic could not decode is answered here with the code gRPC's
//! conventions give it (see [`status::request_decoding_error`]) before it is counted.

use std::future::Future;
use std::pin::Pin;
use std::task::{Context, Poll};
use std::time::Instant;

use http::HeaderMap;
use http_body::{Body, Frame, SizeHint};
use tonic::Code;
use tower::{Layer, Service};

use crate::grpc::status;
use crate::metrics;

/// The RewardService methods, the only values the `method` label takes.
const METHODS: &[&str] = &[
    "OpenEpisode",
    "StreamFrames",
    "PushFrames",
    "StepBatch",
    "OpenEpisodes",
    "Recheck",
    "GetEpisode",
    "CloseEpisode",
];

const SERVICE_PREFIX: &str = "/t2reward.v1.RewardService/";

/// The method a request path names, if it is one of the RewardService's.
fn method_of(path: &str) -> Option<&'static str> {
    let name = path.strip_prefix(SERVICE_PREFIX)?;
    METHODS.iter().copied().find(|&m| m == name)
}

fn grpc_status(headers: &HeaderMap) -> Option<Code> {
    headers
        .get("grpc-status")
        .map(|value| Code::from_bytes(value.as_bytes()))
}

/// Adds [`RpcAccounting`] around a service.
#[derive(Debug, Clone, Copy, Default)]
pub struct RpcAccountingLayer;

impl<S> Layer<S> for RpcAccountingLayer {
    type Service = RpcAccounting<S>;

    fn layer(&self, inner: S) -> Self::Service {
        RpcAccounting { inner }
    }
}

/// See the module documentation.
#[derive(Debug, Clone)]
pub struct RpcAccounting<S> {
    inner: S,
}

type BoxFuture<T> = Pin<Box<dyn Future<Output = T> + Send + 'static>>;

impl<S, B, ResBody> Service<http::Request<B>> for RpcAccounting<S>
where
    S: Service<http::Request<B>, Response = http::Response<ResBody>>,
    S::Future: Send + 'static,
    ResBody: Body + Unpin,
{
    type Response = http::Response<AccountedBody<ResBody>>;
    type Error = S::Error;
    type Future = BoxFuture<Result<Self::Response, Self::Error>>;

    fn poll_ready(&mut self, cx: &mut Context<'_>) -> Poll<Result<(), Self::Error>> {
        self.inner.poll_ready(cx)
    }

    fn call(&mut self, request: http::Request<B>) -> Self::Future {
        let method = method_of(request.uri().path());
        let started = Instant::now();
        let response = self.inner.call(request);
        Box::pin(async move {
            let mut response = response.await?;
            if method.is_some() {
                recode_decoding_failure(response.headers_mut());
            }
            let mut call = method.map(|method| Call { method, started });
            if let Some(code) = grpc_status(response.headers())
                && let Some(call) = call.take()
            {
                call.finish(code);
            }
            Ok(response.map(|inner| AccountedBody { inner, call }))
        })
    }
}

/// Rewrites a trailers-only decoding failure of tonic's into the client's error, its
/// code and kind from the one status table.
fn recode_decoding_failure(headers: &mut HeaderMap) {
    let Some(status) = tonic::Status::from_header_map(headers) else {
        return;
    };
    let Some(error) = status::request_decoding_error(&status) else {
        return;
    };
    // The status is tonic's own, so its headers are valid; a failure leaves tonic's.
    let _ = tonic::Status::from(error).add_header(headers);
}

/// A call not yet finished.
#[derive(Debug)]
struct Call {
    method: &'static str,
    started: Instant,
}

impl Call {
    fn finish(self, code: Code) {
        metrics::rpc_duration(self.method, code, self.started.elapsed());
    }
}

/// A response body that records its call when the trailers pass.
#[derive(Debug)]
pub struct AccountedBody<B> {
    inner: B,
    call: Option<Call>,
}

impl<B> Drop for AccountedBody<B> {
    fn drop(&mut self) {
        if let Some(call) = self.call.take() {
            call.finish(Code::Cancelled);
        }
    }
}

impl<B: Body + Unpin> Body for AccountedBody<B> {
    type Data = B::Data;
    type Error = B::Error;

    fn poll_frame(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<Frame<Self::Data>, Self::Error>>> {
        let this = self.get_mut();
        let polled = Pin::new(&mut this.inner).poll_frame(cx);
        match &polled {
            Poll::Ready(Some(Ok(frame))) => {
                if let Some(code) = frame.trailers_ref().and_then(grpc_status)
                    && let Some(call) = this.call.take()
                {
                    call.finish(code);
                }
            }
            Poll::Ready(Some(Err(_))) => {
                if let Some(call) = this.call.take() {
                    call.finish(Code::Unknown);
                }
            }
            // A body that ends without trailers says nothing failed.
            Poll::Ready(None) => {
                if let Some(call) = this.call.take() {
                    call.finish(Code::Ok);
                }
            }
            Poll::Pending => {}
        }
        polled
    }

    fn is_end_stream(&self) -> bool {
        self.inner.is_end_stream()
    }

    fn size_hint(&self) -> SizeHint {
        self.inner.size_hint()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_reward_service_methods_are_labels() {
        assert_eq!(
            method_of("/t2reward.v1.RewardService/PushFrames"),
            Some("PushFrames")
        );
        assert_eq!(method_of("/t2reward.v1.RewardService/Nope"), None);
        assert_eq!(method_of("/grpc.health.v1.Health/Check"), None);
    }
}
