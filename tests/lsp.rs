//! The end-to-end tests of `dexterc lsp`: runs the pytest-lsp suite in
//! `tests/lsp/` against the binary cargo built, and fails with it. Without
//! pytest-lsp installed this fails too, saying how to install it: a
//! missing tool must not pass as a green run.

use std::path::Path;
use std::process::Command;

#[test]
fn the_pytest_lsp_suite_passes() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let probe = Command::new("python3").args(["-c", "import pytest_lsp"]).output();
    match probe {
        Ok(out) if out.status.success() => {}
        _ => panic!(
            "pytest-lsp is not importable by python3; run `python3 -m pip install -r tests/lsp/requirements.txt`"
        ),
    }
    let status = Command::new("python3")
        .args(["-m", "pytest", "-q", "-p", "no:cacheprovider", "tests/lsp"])
        .env("DEXTERC", env!("CARGO_BIN_EXE_dexterc"))
        .current_dir(root)
        .status()
        .expect("run python3 -m pytest");
    assert!(status.success(), "the pytest-lsp suite in tests/lsp failed (its output is above)");
}

/// Raw frames on the binary's stdin: unreadable frames are skipped, a
/// request before `initialize` and one after `shutdown` are refused with
/// the protocol's codes, and `exit` after `shutdown` is status 0.
#[test]
fn the_server_survives_garbage_and_follows_the_lifecycle() {
    use std::io::{Read, Write};
    let frame = |body: &[u8]| {
        let mut out = format!("Content-Length: {}\r\n\r\n", body.len()).into_bytes();
        out.extend_from_slice(body);
        out
    };
    let mut input = Vec::new();
    input.extend(frame(br#"{"jsonrpc":"2.0","id":1,"method":"textDocument/hover","params":{}}"#));
    input.extend(frame(b"\xff\xfe\x00 not UTF-8"));
    input.extend(frame(b"{ not json"));
    input.extend(frame(br#"{"jsonrpc":"2.0","id":2,"method":"initialize","params":{"capabilities":{}}}"#));
    input.extend(frame(br#"{"jsonrpc":"2.0","method":"textDocument/didOpen","params":{"textDocument":{"uri":"file:///nonexistent/a.dx","languageId":"dexter","version":1,"text":"robot r {\n  can \u00e9"}}}"#));
    input.extend(frame(br#"{"jsonrpc":"2.0","id":3,"method":"shutdown"}"#));
    input.extend(frame(br#"{"jsonrpc":"2.0","id":4,"method":"textDocument/hover","params":{}}"#));
    input.extend(frame(br#"{"jsonrpc":"2.0","method":"exit"}"#));
    let mut child = Command::new(env!("CARGO_BIN_EXE_dexterc"))
        .arg("lsp")
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("start dexterc lsp");
    child.stdin.take().unwrap().write_all(&input).unwrap();
    let mut output = String::new();
    child.stdout.take().unwrap().read_to_string(&mut output).unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(0), "{output}");
    let bodies: Vec<serde_json::Value> = output
        .split("Content-Length: ")
        .filter_map(|frame| frame.split_once("\r\n\r\n"))
        .map(|(_, body)| serde_json::from_str(body).expect("a JSON body"))
        .collect();
    let response =
        |id: i64| bodies.iter().find(|b| b["id"] == id).unwrap_or_else(|| panic!("no answer to {id}"));
    assert_eq!(response(1)["error"]["code"], -32002);
    assert!(response(2)["result"]["capabilities"]["hoverProvider"] == true);
    assert!(response(3)["result"].is_null() && response(3).get("error").is_none());
    assert_eq!(response(4)["error"]["code"], -32600);
    let diagnostics =
        bodies.iter().find(|b| b["method"] == "textDocument/publishDiagnostics").expect("diagnostics");
    assert_eq!(diagnostics["params"]["diagnostics"][0]["code"], "E0001");
}
