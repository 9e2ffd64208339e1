//! The two HTTP APIs: each checks the request's shape, records the call, applies the
//! script's fault if there is one, and otherwise answers like a good VLM.

use std::sync::Arc;

use axum::Json;
use axum::body::{Body, Bytes};
use axum::extract::State;
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde_json::{Value, json};

use crate::answers;
use crate::fake_vlm::{ANTHROPIC_KEY, Call, InFlight, MODEL, Shared, lock};
use crate::script::Fault;
use crate::stage::recognise;

fn violation(shared: &Shared, what: String) -> Response {
    lock(&shared.violations).push(what.clone());
    (StatusCode::BAD_REQUEST, what).into_response()
}

pub(crate) async fn openai(
    State(shared): State<Arc<Shared>>,
    headers: HeaderMap,
    Json(body): Json<Value>,
) -> Response {
    let _flight = InFlight::enter(&shared);
    if body["model"] != MODEL {
        return violation(&shared, format!("model {}", body["model"]));
    }
    // Exactly one of the two length fields, as OpenAI's API takes either.
    let token_limit = match (
        body["max_tokens"].as_u64(),
        body["max_completion_tokens"].as_u64(),
    ) {
        (Some(n), None) => ("max_tokens", n),
        (None, Some(n)) => ("max_completion_tokens", n),
        _ => {
            return violation(
                &shared,
                "one of max_tokens and max_completion_tokens expected".into(),
            );
        }
    };
    let Some(temperature) = body["temperature"].as_f64() else {
        return violation(&shared, "a numeric temperature expected".into());
    };
    let Some(messages) = body["messages"].as_array() else {
        return violation(&shared, "no messages".into());
    };
    let system = messages
        .iter()
        .find(|m| m["role"] == "system")
        .and_then(|m| m["content"].as_str())
        .unwrap_or("")
        .to_owned();
    let Some(user) = messages.iter().find(|m| m["role"] == "user") else {
        return violation(&shared, "no user message".into());
    };
    let parts = user["content"].as_array().cloned().unwrap_or_default();
    let text: String = parts
        .iter()
        .filter(|p| p["type"] == "text")
        .filter_map(|p| p["text"].as_str())
        .collect();
    let images: Vec<&str> = parts
        .iter()
        .filter(|p| p["type"] == "image_url")
        .filter_map(|p| p["image_url"]["url"].as_str())
        .collect();
    if images
        .iter()
        .any(|url| !url.starts_with("data:image/png;base64,iVBOR"))
    {
        return violation(&shared, "image is not a PNG data URL".into());
    }
    let stage = recognise(&text);
    if stage.needs_image() && images.is_empty() {
        return violation(&shared, format!("{stage:?} without the image"));
    }
    let call = Call {
        stage,
        api: "openai",
        system,
        user: text,
        has_image: !images.is_empty(),
        token_limit,
        temperature,
    };
    respond(&shared, call, credentials(&headers, "authorization"), |answer| {
        json!({
            "id": "chatcmpl-1",
            "object": "chat.completion",
            "model": MODEL,
            "choices": [{"index": 0, "message": {"role": "assistant", "content": answer}, "finish_reason": "stop"}],
        })
    })
    .await
}

pub(crate) async fn anthropic(
    State(shared): State<Arc<Shared>>,
    headers: HeaderMap,
    Json(body): Json<Value>,
) -> Response {
    let _flight = InFlight::enter(&shared);
    if headers.get("x-api-key").and_then(|v| v.to_str().ok()) != Some(ANTHROPIC_KEY) {
        return violation(&shared, "x-api-key".into());
    }
    if headers
        .get("anthropic-version")
        .and_then(|v| v.to_str().ok())
        != Some("2023-06-01")
    {
        return violation(&shared, "anthropic-version".into());
    }
    let (Some(max_tokens), Some(temperature)) =
        (body["max_tokens"].as_u64(), body["temperature"].as_f64())
    else {
        return violation(&shared, "max_tokens and temperature expected".into());
    };
    if body["model"] != MODEL {
        return violation(&shared, format!("model {}", body["model"]));
    }
    let system = body["system"].as_str().unwrap_or("").to_owned();
    let content = body["messages"][0]["content"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    if body["messages"][0]["role"] != "user" {
        return violation(&shared, "first message must be the user's".into());
    }
    let text: String = content
        .iter()
        .filter(|b| b["type"] == "text")
        .filter_map(|b| b["text"].as_str())
        .collect();
    let has_image = content.iter().any(|b| {
        b["type"] == "image"
            && b["source"]["type"] == "base64"
            && b["source"]["media_type"] == "image/png"
            && b["source"]["data"]
                .as_str()
                .is_some_and(|d| d.starts_with("iVBOR"))
    });
    let call = Call {
        stage: recognise(&text),
        api: "anthropic",
        system,
        user: text,
        has_image,
        token_limit: ("max_tokens", max_tokens),
        temperature,
    };
    respond(
        &shared,
        call,
        credentials(&headers, "x-api-key"),
        |answer| {
            json!({
                "id": "msg_1",
                "type": "message",
                "role": "assistant",
                "model": MODEL,
                "content": [{"type": "text", "text": answer}],
                "stop_reason": "end_turn",
            })
        },
    )
    .await
}

/// The value of the credential header `name`, for [`Fault::EchoCredentials`].
fn credentials(headers: &HeaderMap, name: &str) -> String {
    let value = headers.get(name).and_then(|v| v.to_str().ok());
    format!("{name}: {}", value.unwrap_or(""))
}

/// Records the call, then answers it as the script says; `envelope` wraps an answer's
/// text in the API's JSON, `credentials` is what the request authenticated with.
async fn respond(
    shared: &Shared,
    call: Call,
    credentials: String,
    envelope: impl Fn(&str) -> Value,
) -> Response {
    let stage = call.stage;
    let user = call.user.clone();
    lock(&shared.calls).push(call);
    let (delay, fault, retry_after, garbage) = {
        let mut script = lock(&shared.script);
        (
            script.delay.get(&stage).copied(),
            script.next_fault(),
            script.retry_after,
            script.garbage.contains(&stage),
        )
    };
    if let Some(delay) = delay {
        tokio::time::sleep(delay).await;
    }
    let answer = || {
        if garbage {
            return answers::garbage();
        }
        let script = lock(&shared.script);
        let mut broken_sent = lock(&shared.broken_sent);
        answers::answer(&script, &mut broken_sent, stage, &user)
    };
    match fault {
        None => Json(envelope(&answer())).into_response(),
        Some(Fault::Slow(wait)) => {
            tokio::time::sleep(wait).await;
            Json(envelope(&answer())).into_response()
        }
        Some(Fault::Status(code)) => {
            let status = StatusCode::from_u16(code).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
            let mut response = (status, "try later").into_response();
            if let Some(value) = retry_after.and_then(|s| s.to_string().parse().ok()) {
                response.headers_mut().insert(header::RETRY_AFTER, value);
            }
            response
        }
        Some(Fault::Garbage) => Json(envelope(&answers::garbage())).into_response(),
        Some(Fault::NotJson) => (
            StatusCode::OK,
            [(header::CONTENT_TYPE, "text/html")],
            "<html><body><h1>502 Bad Gateway</h1></body></html>",
        )
            .into_response(),
        Some(Fault::CutShort) => cut_short(envelope(&answer()).to_string()),
        Some(Fault::Huge(bytes)) => huge(bytes),
        Some(Fault::EchoCredentials) => (
            StatusCode::BAD_REQUEST,
            format!("rejected request with {credentials}"),
        )
            .into_response(),
        Some(Fault::ContextOverflow) => (
            StatusCode::BAD_REQUEST,
            "This model's maximum context length is 4096 tokens. However, you requested \
             5143 tokens (4119 in the messages, 1024 in the completion).",
        )
            .into_response(),
        Some(Fault::Truncated) => {
            let mut body = envelope(&answer());
            if let Some(reason) = body.pointer_mut("/choices/0/finish_reason") {
                *reason = json!("length");
            }
            if let Some(reason) = body.pointer_mut("/stop_reason") {
                *reason = json!("max_tokens");
            }
            Json(body).into_response()
        }
    }
}

/// A 200 of `bytes` spaces in 64 KiB chunks, with no Content-Length: only a reader that
/// counts what it has read can stop it.
fn huge(bytes: usize) -> Response {
    const CHUNK: usize = 64 * 1024;
    let chunk = Bytes::from(vec![b' '; CHUNK]);
    let chunks = (0..bytes.div_ceil(CHUNK)).map(move |i| {
        let len = CHUNK.min(bytes - i * CHUNK);
        Ok::<_, std::io::Error>(chunk.slice(..len))
    });
    let mut response = Response::new(Body::from_stream(futures::stream::iter(chunks)));
    response.headers_mut().insert(
        header::CONTENT_TYPE,
        header::HeaderValue::from_static("application/json"),
    );
    response
}

/// A 200 whose body stops halfway: the declared length is the whole body's, the stream
/// sends the first half and then fails, so the server closes the connection.
fn cut_short(body: String) -> Response {
    let whole = Bytes::from(body);
    let half = whole.slice(..whole.len() / 2);
    let chunks: Vec<Result<Bytes, std::io::Error>> = vec![
        Ok(half),
        Err(std::io::Error::new(
            std::io::ErrorKind::ConnectionReset,
            "the fake VLM drops the connection mid-response",
        )),
    ];
    let mut response = Response::new(Body::from_stream(futures::stream::iter(chunks)));
    let headers = response.headers_mut();
    headers.insert(
        header::CONTENT_TYPE,
        header::HeaderValue::from_static("application/json"),
    );
    headers.insert(
        header::CONTENT_LENGTH,
        header::HeaderValue::from(whole.len()),
    );
    response
}
