//! One HTTP POST over `wasi:http`, blocking. The host decides whether the
//! request may go out at all (its allowlist) and bounds the connect and
//! first-byte times; `budget_ms` only asks for less.

use dexter_llm::LlmError;
use wasi::http::outgoing_handler;
use wasi::http::types::{ErrorCode, Fields, Method, OutgoingBody, OutgoingRequest, RequestOptions, Scheme};
use wasi::io::streams::StreamError;

pub struct Answer {
    pub status: u16,
    pub retry_after: Option<String>,
    pub body: Vec<u8>,
}

/// The most of an answer's body read; a model's answer is far smaller.
const MAX_BODY: usize = 16 << 20;

pub fn post(url: &str, bearer: Option<&str>, body: &[u8], budget_ms: u64) -> Result<Answer, LlmError> {
    let (scheme, rest) = if let Some(rest) = url.strip_prefix("https://") {
        (Scheme::Https, rest)
    } else if let Some(rest) = url.strip_prefix("http://") {
        (Scheme::Http, rest)
    } else {
        return Err(LlmError::BadRequest(format!("base URL `{url}` is neither http:// nor https://")));
    };
    let (authority, path) = match rest.find('/') {
        Some(i) => (&rest[..i], &rest[i..]),
        None => (rest, "/"),
    };
    // A length, not chunks: some local servers read no chunked bodies.
    let mut headers = vec![
        ("content-type".to_string(), b"application/json".to_vec()),
        ("content-length".to_string(), body.len().to_string().into_bytes()),
    ];
    if let Some(key) = bearer {
        headers.push(("authorization".to_string(), format!("Bearer {key}").into_bytes()));
    }
    let fields =
        Fields::from_list(&headers).map_err(|e| LlmError::BadRequest(format!("bad header: {e:?}")))?;
    let request = OutgoingRequest::new(fields);
    let invalid = |what: &str| LlmError::BadRequest(format!("invalid {what} in `{url}`"));
    request.set_method(&Method::Post).map_err(|_| invalid("method"))?;
    request.set_scheme(Some(&scheme)).map_err(|_| invalid("scheme"))?;
    request.set_authority(Some(authority)).map_err(|_| invalid("host"))?;
    request.set_path_with_query(Some(path)).map_err(|_| invalid("path"))?;
    let outgoing = request.body().map_err(|_| invalid("body"))?;

    let options = RequestOptions::new();
    let nanos = budget_ms.saturating_mul(1_000_000);
    let _ = options.set_connect_timeout(Some(nanos));
    let _ = options.set_first_byte_timeout(Some(nanos));
    let _ = options.set_between_bytes_timeout(Some(nanos));

    let future = outgoing_handler::handle(request, Some(options)).map_err(|e| error(url, e))?;
    let sent = (|| {
        let stream = outgoing.write().map_err(|_| invalid("body"))?;
        for chunk in body.chunks(4096) {
            stream
                .blocking_write_and_flush(chunk)
                .map_err(|e| LlmError::Unavailable(format!("sending to {url}: {e:?}")))?;
        }
        drop(stream);
        OutgoingBody::finish(outgoing, None).map_err(|e| error(url, e))
    })();

    // A request the host refused closes the body stream: its reason is in
    // the response, so look there before blaming the write.
    future.subscribe().block();
    let response = match future.get() {
        Some(Ok(Ok(response))) => response,
        Some(Ok(Err(e))) => return Err(error(url, e)),
        _ => return Err(LlmError::Unavailable(format!("no answer from {url}"))),
    };
    sent?;
    let status = response.status();
    let retry_after =
        response.headers().get("retry-after").first().map(|v| String::from_utf8_lossy(v).into_owned());
    let incoming = response.consume().map_err(|_| LlmError::Unavailable(format!("no body from {url}")))?;
    let stream = incoming.stream().map_err(|_| LlmError::Unavailable(format!("no body from {url}")))?;
    let mut bytes = Vec::new();
    loop {
        match stream.blocking_read(64 << 10) {
            Ok(chunk) => {
                bytes.extend_from_slice(&chunk);
                if bytes.len() > MAX_BODY {
                    return Err(LlmError::Unavailable(format!("{url} answered with over 16 MiB")));
                }
            }
            Err(StreamError::Closed) => break,
            Err(StreamError::LastOperationFailed(e)) => {
                return Err(LlmError::Unavailable(format!("reading from {url}: {}", e.to_debug_string())));
            }
        }
    }
    Ok(Answer { status, retry_after, body: bytes })
}

fn error(url: &str, code: ErrorCode) -> LlmError {
    match code {
        ErrorCode::ConnectionTimeout
        | ErrorCode::ConnectionReadTimeout
        | ErrorCode::ConnectionWriteTimeout => LlmError::Timeout,
        ErrorCode::HttpRequestDenied => LlmError::Unavailable(format!(
            "the host denied the request to {url}: not in the plugin's allowlist"
        )),
        other => LlmError::Unavailable(format!("{url}: {other:?}")),
    }
}

pub fn sleep_ms(ms: u32) {
    wasi::clocks::monotonic_clock::subscribe_duration(u64::from(ms) * 1_000_000).block();
}
