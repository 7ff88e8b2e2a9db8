//! The shipped LLM plugins end to end: `openai-compatible` against a
//! loopback server speaking the chat-completions API (127.0.0.1 only),
//! through `wasi:http` and the host's allowlist; `replay` answering from a
//! cassette.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use dexter_host::llm::PluginProvider;
use dexter_host::{Grant, Host, Limits, Permissions, Plugin, Sandbox};
use dexter_llm::cassette::{Cassette, Recorder};
use dexter_llm::{
    Completion, LlmError, LlmProvider, Message, Options, ProviderError, ProviderInfo, Request, Role,
};
use dexter_plugins::Shipped;

/// One request as the server saw it.
#[derive(Clone, Debug)]
struct Seen {
    path: String,
    authorization: Option<String>,
    body: serde_json::Value,
}

/// A chat-completions server on a loopback port answering with the
/// scripted (status, extra headers, body) in turn, the last repeated; a
/// status of 0 never answers.
struct Server {
    port: u16,
    seen: Arc<Mutex<Vec<Seen>>>,
}

impl Server {
    fn start(script: Vec<(u16, &'static str, String)>) -> Server {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let port = listener.local_addr().unwrap().port();
        let seen = Arc::new(Mutex::new(Vec::new()));
        let log = seen.clone();
        std::thread::spawn(move || {
            for (n, stream) in listener.incoming().enumerate() {
                let Ok(stream) = stream else { return };
                let (status, headers, body) = script[n.min(script.len() - 1)].clone();
                let log = log.clone();
                std::thread::spawn(move || serve(stream, status, headers, &body, &log));
            }
        });
        Server { port, seen }
    }

    fn seen(&self) -> Vec<Seen> {
        self.seen.lock().unwrap().clone()
    }
}

fn serve(stream: TcpStream, status: u16, headers: &str, body: &str, log: &Mutex<Vec<Seen>>) {
    let mut reader = BufReader::new(stream.try_clone().unwrap());
    let mut line = String::new();
    reader.read_line(&mut line).unwrap();
    let path = line.split_whitespace().nth(1).unwrap_or("").to_string();
    let (mut length, mut authorization) = (0, None);
    loop {
        let mut header = String::new();
        reader.read_line(&mut header).unwrap();
        let header = header.trim_end();
        if header.is_empty() {
            break;
        }
        let (name, value) = header.split_once(':').unwrap();
        match name.to_ascii_lowercase().as_str() {
            "content-length" => length = value.trim().parse().unwrap(),
            "authorization" => authorization = Some(value.trim().to_string()),
            _ => {}
        }
    }
    let mut request = vec![0; length];
    reader.read_exact(&mut request).unwrap();
    log.lock().unwrap().push(Seen { path, authorization, body: serde_json::from_slice(&request).unwrap() });
    if status == 0 {
        std::thread::sleep(Duration::from_secs(30));
        return;
    }
    let mut stream = stream;
    let answer = format!(
        "HTTP/1.1 {status} X\r\ncontent-type: application/json\r\ncontent-length: {}\r\nconnection: close\r\n{headers}\r\n{body}",
        body.len()
    );
    let _ = stream.write_all(answer.as_bytes());
}

fn ok_body(content: &str) -> String {
    serde_json::json!({
        "model": "loopback-1",
        "choices": [{"index": 0, "message": {"role": "assistant", "content": content}}],
        "usage": {"prompt_tokens": 12, "completion_tokens": 3}
    })
    .to_string()
}

fn request(text: &str) -> Request {
    Request {
        messages: vec![Message::new(Role::System, "You plan for robots."), Message::new(Role::User, text)],
        options: Options { json_mode: true, ..Options::default() },
    }
}

/// The plugin with its manifest narrowed to `allowed`, talking to `port`.
fn shipped_provider(
    host: &Host,
    shipped: Shipped,
    allowed: &[String],
    config: &[(&str, String)],
) -> PluginProvider {
    let plugin = Plugin::with_manifest(host, shipped.name, shipped.wasm, Some(shipped.manifest)).unwrap();
    let operator = Permissions { http: allowed.to_vec(), env: vec!["OPENAI_API_KEY".into()] };
    let config: BTreeMap<String, String> = config.iter().map(|(k, v)| (k.to_string(), v.clone())).collect();
    let mut grant = Grant::for_plugin(&plugin, Some(&operator), config);
    // The manifest grants loopback on 8080 and 11434 only; a test server's
    // port is random, so the test grants it here, as an operator's
    // manifest override would.
    grant.permissions.http = allowed.to_vec();
    let limits = Limits { deadline: Duration::from_secs(10), ..Limits::default() };
    let sandbox = Sandbox::new(host, &plugin, limits, grant).unwrap();
    PluginProvider::new(&plugin, sandbox).unwrap()
}

fn loopback(server: &Server) -> Vec<(&'static str, String)> {
    vec![
        ("base_url", format!("http://127.0.0.1:{}/v1", server.port)),
        ("OPENAI_API_KEY", "sk-loopback".into()),
        ("model", "loopback-1".into()),
    ]
}

#[test]
fn openai_compatible_retries_after_429_and_sends_what_it_was_asked() {
    let server = Server::start(vec![
        (429, "retry-after: 0.05\r\n", r#"{"error": {"message": "slow down"}}"#.into()),
        (200, "", ok_body("{\"plan\": 1}")),
    ]);
    let host = Host::new(None).unwrap();
    let allowed = vec![format!("127.0.0.1:{}", server.port)];
    let mut provider =
        shipped_provider(&host, dexter_plugins::OPENAI_COMPATIBLE, &allowed, &loopback(&server));
    let completion = provider.complete(&request("Split the task.")).unwrap().unwrap();
    assert_eq!(completion.content, "{\"plan\": 1}");
    assert_eq!((completion.model.as_str(), completion.usage.prompt_tokens), ("loopback-1", 12));
    let seen = server.seen();
    assert_eq!(seen.len(), 2, "one 429, one success");
    assert_eq!(seen[1].path, "/v1/chat/completions");
    assert_eq!(seen[1].authorization.as_deref(), Some("Bearer sk-loopback"));
    assert_eq!(seen[1].body["messages"][1]["content"], "Split the task.");
    assert_eq!(seen[1].body["response_format"]["type"], "json_object");
    assert!(
        provider.log().iter().any(|(level, m)| level == "warn" && m.contains("retry 1")),
        "{:?}",
        provider.log()
    );
}

#[test]
fn openai_compatible_reports_a_refused_key_and_a_silent_server() {
    let server =
        Server::start(vec![(401, "", r#"{"error": {"message": "Incorrect API key provided"}}"#.into())]);
    let host = Host::new(None).unwrap();
    let allowed = vec![format!("127.0.0.1:{}", server.port)];
    let mut provider =
        shipped_provider(&host, dexter_plugins::OPENAI_COMPATIBLE, &allowed, &loopback(&server));
    let answer = provider.complete(&request("hi")).unwrap();
    assert_eq!(answer, Err(LlmError::Unauthorized("HTTP 401: Incorrect API key provided".into())));
    assert_eq!(server.seen().len(), 1, "a 401 is not retried");

    let silent = Server::start(vec![(0, "", String::new())]);
    let allowed = vec![format!("127.0.0.1:{}", silent.port)];
    let mut provider =
        shipped_provider(&host, dexter_plugins::OPENAI_COMPATIBLE, &allowed, &loopback(&silent));
    let mut asked = request("hi");
    asked.options.timeout_ms = 300;
    let started = std::time::Instant::now();
    assert_eq!(provider.complete(&asked).unwrap(), Err(LlmError::Timeout));
    assert!(started.elapsed() < Duration::from_secs(5), "took {:?}", started.elapsed());
}

#[test]
fn a_host_outside_the_allowlist_is_denied_before_anything_is_sent() {
    let server = Server::start(vec![(200, "", ok_body("never"))]);
    let host = Host::new(None).unwrap();
    // Allowed: the same address on another port. Ports are compared after
    // normalisation, so this must not match.
    let allowed = vec![format!("127.0.0.1:{}", server.port.wrapping_add(1))];
    let mut provider =
        shipped_provider(&host, dexter_plugins::OPENAI_COMPATIBLE, &allowed, &loopback(&server));
    match provider.complete(&request("hi")).unwrap() {
        Err(LlmError::Unavailable(message)) => assert!(message.contains("denied"), "{message}"),
        other => panic!("expected a denial, got {other:?}"),
    }
    assert!(server.seen().is_empty(), "nothing reached the server");
    let log = provider.log();
    assert!(
        log.iter().any(|(level, m)| level == "denied" && m.contains(&format!("127.0.0.1:{}", server.port))),
        "{log:?}"
    );
}

/// The loopback server's answers, recorded through the host's `Recorder`.
struct Fixed(&'static str);

impl LlmProvider for Fixed {
    fn info(&mut self) -> Result<ProviderInfo, ProviderError> {
        Ok(ProviderInfo { name: "fixed".into(), version: "1".into(), models: vec![] })
    }
    fn complete(&mut self, r: &Request) -> Result<Result<Completion, LlmError>, ProviderError> {
        let last = &r.messages.last().unwrap().content;
        Ok(Ok(Completion {
            content: format!("{} -> {last}", self.0),
            model: "m".into(),
            usage: Default::default(),
        }))
    }
}

#[test]
fn replay_answers_a_recorded_session_bit_for_bit_and_fails_loudly_on_a_new_request() {
    let dir = std::env::temp_dir().join(format!("dexter-replay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("session.json");
    let mut recorder = Recorder::new(Fixed("answer"), &path);
    let live: Vec<_> = ["one", "two"].iter().map(|t| recorder.complete(&request(t)).unwrap()).collect();

    let host = Host::new(None).unwrap();
    let cassette = std::fs::read_to_string(&path).unwrap();
    Cassette::parse(&cassette).unwrap();
    let config = [("cassette", cassette), ("cassette_name", "session.json".to_string())];
    let mut replay = shipped_provider(&host, dexter_plugins::REPLAY, &[], &config);
    let replayed: Vec<_> = ["one", "two"].iter().map(|t| replay.complete(&request(t)).unwrap()).collect();
    assert_eq!(live, replayed);

    let error = replay.complete(&request("three")).unwrap_err();
    assert!(error.message.contains("replay"), "{error}");
    let log = replay.log();
    assert!(
        log.iter().any(|(level, m)| level == "error" && m.contains("session.json has no answer")),
        "{log:?}"
    );
    // After the trap the plugin is instantiated afresh and answers again.
    assert_eq!(replay.complete(&request("one")).unwrap(), live[0]);
    std::fs::remove_dir_all(&dir).unwrap();
}
