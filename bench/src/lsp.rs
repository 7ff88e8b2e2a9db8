//! `bench-lsp`: the time from a `didChange` to its `publishDiagnostics` in a
//! generated mission of 10 000 lines, through the server's real message
//! loop (in process, on `lsp-server`'s memory connection, so the figure is
//! the server's and not the pipe's). Edits alternate between making and
//! fixing a typo in one robot's skill list, near the middle of the file,
//! sent as incremental changes 60 ms apart (a fast typist's pace; closer
//! edits are a burst, which the server debounces). Printed: median and
//! best over the runs, with the default debounce or the one given.
//!
//! Usage: `cargo run --release -p dexter-bench --no-default-features --bin bench-lsp [RUNS [DEBOUNCE_MS]]`

mod generate;

use std::time::{Duration, Instant};

use lsp_server::{Connection, Message, Notification, Request, RequestId};
use serde_json::json;

fn main() {
    let mut args = std::env::args().skip(1);
    let runs: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(30);
    // One configuration per process: a second server in the same process
    // measured slower (the first one's freed memory), whichever ran second.
    let debounce = args
        .next()
        .and_then(|a| a.parse().ok())
        .map_or(dexter_lsp::server::DEFAULT_DEBOUNCE, Duration::from_millis);
    let text = generate::mission(10_000);
    let lines = text.lines().count();
    println!("bench-lsp: didChange -> publishDiagnostics, {lines} lines, {runs} edits (median / best)");
    let (median, best) = measure(&text, debounce, runs);
    println!(
        "  debounce {:>2} ms: {median:7.2} ms / {best:7.2} ms   target: under 30 ms",
        debounce.as_millis()
    );
}

fn measure(text: &str, debounce: Duration, runs: usize) -> (f64, f64) {
    let (server, client) = Connection::memory();
    let thread = std::thread::spawn(move || dexter_lsp::Server::serve(&server, debounce));
    let dir = std::env::temp_dir().join(format!("dexter-bench-lsp-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch folder");
    let uri = dexter_lsp::uri::from_path(&dir.join("generated.dx")).expect("a file URI");
    let send = |m: Message| client.sender.send(m).expect("server running");
    send(Request::new(RequestId::from(1), "initialize".into(), json!({ "capabilities": {} })).into());
    wait(&client, |m| matches!(m, Message::Response(_)));
    send(Notification::new("initialized".into(), json!({})).into());
    send(
        Notification::new(
            "textDocument/didOpen".into(),
            json!({ "textDocument": { "uri": uri.as_str(), "languageId": "dexter", "version": 0, "text": text } }),
        )
        .into(),
    );
    wait(&client, |m| is_diagnostics(m, 0));

    // `can skill_…` of the last robot before the middle: typo in, typo out.
    let at = text[..text.len() / 2].rfind("    can ").expect("a robot in the first half") + 8;
    let line = text[..at].matches('\n').count();
    let column = at - text[..at].rfind('\n').map_or(0, |i| i + 1);
    let mut samples = Vec::new();
    for version in 1..=runs as i32 {
        let (range, insert) = if version % 2 == 1 {
            (
                json!({ "start": { "line": line, "character": column }, "end": { "line": line, "character": column } }),
                "x",
            )
        } else {
            (
                json!({ "start": { "line": line, "character": column }, "end": { "line": line, "character": column + 1 } }),
                "",
            )
        };
        // A pause between edits, as between keystrokes, so each edit is a
        // lone one and not part of a burst (which the server debounces).
        std::thread::sleep(Duration::from_millis(60));
        let start = Instant::now();
        send(
            Notification::new(
                "textDocument/didChange".into(),
                json!({ "textDocument": { "uri": uri.as_str(), "version": version },
                        "contentChanges": [{ "range": range, "text": insert }] }),
            )
            .into(),
        );
        wait(&client, |m| is_diagnostics(m, version));
        samples.push(start.elapsed().as_secs_f64() * 1000.0);
    }
    send(Request::new(RequestId::from(2), "shutdown".into(), json!(null)).into());
    wait(&client, |m| matches!(m, Message::Response(_)));
    send(Notification::new("exit".into(), json!(null)).into());
    let _ = thread.join();
    let _ = std::fs::remove_dir_all(&dir);
    samples.sort_by(f64::total_cmp);
    (samples[samples.len() / 2], samples[0])
}

fn is_diagnostics(message: &Message, version: i32) -> bool {
    matches!(message, Message::Notification(n)
        if n.method == "textDocument/publishDiagnostics" && n.params["version"] == version)
}

fn wait(client: &Connection, done: impl Fn(&Message) -> bool) {
    loop {
        let message = client.receiver.recv_timeout(Duration::from_secs(60)).expect("the server answers");
        if done(&message) {
            return;
        }
    }
}
