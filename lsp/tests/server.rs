//! In-process tests of the server: the lifecycle, bad input (half-typed
//! files, unsaved and deleted files, non-UTF-8 imports, malformed
//! messages), incremental work, the symbol index and rename edits.

use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::time::Duration;

use dexter_compiler::workspace::{MemoryFileSystem, Workspace};
use dexter_lsp::Server;
use dexter_lsp::index::Index;
use lsp_server::{Message, Notification, Request, RequestId, Response};
use serde_json::{Value, json};

/// A server whose messages land in a list, on a scratch workspace folder.
struct Harness {
    server: Server,
    sent: Rc<RefCell<Vec<Message>>>,
    root: PathBuf,
    next_id: i32,
}

impl Harness {
    fn new(name: &str) -> Self {
        let root = std::env::temp_dir().join(format!("dexter-lsp-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        std::fs::create_dir_all(&root).unwrap();
        let sent = Rc::new(RefCell::new(Vec::new()));
        let sink = sent.clone();
        let server = Server::new(Box::new(move |m| sink.borrow_mut().push(m)), Duration::ZERO);
        Harness { server, sent, root, next_id: 0 }
    }

    fn uri(&self, name: &str) -> String {
        dexter_lsp::uri::from_path(&self.root.join(name)).unwrap().as_str().to_string()
    }

    fn request(&mut self, method: &str, params: Value) -> Response {
        self.next_id += 1;
        let id = RequestId::from(self.next_id);
        let stop = self.server.handle(Message::Request(Request::new(id.clone(), method.into(), params)));
        assert_eq!(stop, None);
        let sent = self.sent.borrow();
        sent.iter()
            .rev()
            .find_map(|m| match m {
                Message::Response(r) if r.id == id => Some(r.clone()),
                _ => None,
            })
            .expect("every request is answered")
    }

    fn notify(&mut self, method: &str, params: Value) -> Option<u8> {
        self.server.handle(Message::Notification(Notification::new(method.into(), params)))
    }

    fn initialize(&mut self) {
        let root = dexter_lsp::uri::from_path(&self.root).unwrap();
        let response = self.request("initialize", json!({ "capabilities": {}, "rootUri": root.as_str() }));
        assert!(response.response_result.is_ok());
        self.notify("initialized", json!({}));
    }

    fn open(&mut self, name: &str, text: &str) {
        let uri = self.uri(name);
        self.notify(
            "textDocument/didOpen",
            json!({ "textDocument": { "uri": uri, "languageId": "dexter", "version": 1, "text": text } }),
        );
    }

    fn change(&mut self, name: &str, version: i32, text: &str) {
        let uri = self.uri(name);
        self.notify(
            "textDocument/didChange",
            json!({ "textDocument": { "uri": uri, "version": version }, "contentChanges": [{ "text": text }] }),
        );
        // The debounce is zero here: analyse as the loop would on its timer.
        self.server.refresh();
    }

    /// The codes of the last diagnostics published for a file.
    fn codes(&self, name: &str) -> Option<Vec<String>> {
        let uri = self.uri(name);
        self.sent.borrow().iter().rev().find_map(|m| match m {
            Message::Notification(n)
                if n.method == "textDocument/publishDiagnostics" && n.params["uri"] == uri =>
            {
                Some(
                    n.params["diagnostics"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|d| d["code"].as_str().unwrap_or("").to_string())
                        .collect(),
                )
            }
            _ => None,
        })
    }

    fn error_code(response: &Response) -> Option<i32> {
        response.response_result.as_ref().err().map(|e| e.code)
    }
}

impl Drop for Harness {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.root);
    }
}

const FLEET: &str = "skill survey \"look around\" { takes 30 s }\nrobot scout \"a drone\" {\n    count 1\n    flies at 2 m/s\n    can survey\n    starts at (0, 0)\n}\n";
const MISSION: &str = "import \"fleet.dx\"\nworld yard { area 20 m x 20 m }\ntask explore \"map it\"\nmission { eventually explore }\n";

#[test]
fn requests_before_initialize_and_after_shutdown_are_refused_by_the_protocol() {
    let mut h = Harness::new("lifecycle");
    let early = h.request("textDocument/hover", json!({}));
    assert_eq!(Harness::error_code(&early), Some(-32002)); // ServerNotInitialized
    assert_eq!(h.notify("textDocument/didOpen", json!({ "nonsense": true })), None);
    h.initialize();
    let again = h.request("initialize", json!({ "capabilities": {} }));
    assert_eq!(Harness::error_code(&again), Some(-32600));
    let garbage = h.request("textDocument/hover", json!({ "textDocument": 3 }));
    assert_eq!(Harness::error_code(&garbage), Some(-32602)); // InvalidParams
    let unknown = h.request("dexter/unknown", json!(null));
    assert_eq!(Harness::error_code(&unknown), Some(-32601));
    assert!(h.request("shutdown", json!(null)).response_result.is_ok());
    let late = h.request("textDocument/hover", json!({}));
    assert_eq!(Harness::error_code(&late), Some(-32600));
    assert_eq!(h.notify("exit", json!(null)), Some(0));
}

#[test]
fn exit_without_shutdown_is_status_one() {
    let mut h = Harness::new("exit");
    h.initialize();
    assert_eq!(h.notify("exit", json!(null)), Some(1));
}

#[test]
fn half_typed_unsaved_and_deleted_files_are_analysed_from_their_buffers() {
    let mut h = Harness::new("buffers");
    std::fs::write(h.root.join("fleet.dx"), FLEET).unwrap();
    h.initialize();
    h.open("mission.dx", MISSION); // never saved: not on disk
    assert_eq!(h.codes("mission.dx"), Some(vec![]));
    // Half-typed: every prefix of the mission is analysed without a panic,
    // and hover and completion answer on each.
    for end in (0..MISSION.len()).filter(|&i| MISSION.is_char_boundary(i)).step_by(3) {
        h.change("mission.dx", end as i32 + 2, &MISSION[..end]);
        let uri = h.uri("mission.dx");
        let at = json!({ "textDocument": { "uri": uri }, "position": { "line": 1, "character": 3 } });
        assert!(h.request("textDocument/hover", at.clone()).response_result.is_ok());
        assert!(h.request("textDocument/completion", at).response_result.is_ok());
    }
    h.change("mission.dx", 1000, MISSION);
    assert_eq!(h.codes("mission.dx"), Some(vec![]));
    // The open fleet buffer outlives its file.
    h.open("fleet.dx", FLEET);
    std::fs::remove_file(h.root.join("fleet.dx")).unwrap();
    h.change("fleet.dx", 2, &FLEET.replace("can survey", "can surve"));
    assert_eq!(h.codes("fleet.dx"), Some(vec!["E0201".to_string()]));
    // Closed, the deleted file is a failed import of the mission.
    let uri = h.uri("fleet.dx");
    h.notify("textDocument/didClose", json!({ "textDocument": { "uri": uri } }));
    assert_eq!(h.codes("mission.dx"), Some(vec!["E0101".to_string()]));
    assert_eq!(h.codes("fleet.dx"), Some(vec![]));
}

#[test]
fn a_non_utf8_import_is_reported_not_fatal() {
    let mut h = Harness::new("utf8");
    std::fs::write(h.root.join("fleet.dx"), b"skill s \xff\xfe { takes 1 s }\n").unwrap();
    h.initialize();
    h.open("mission.dx", MISSION);
    assert_eq!(h.codes("fleet.dx"), Some(vec!["E0004".to_string()]));
}

#[test]
fn an_edit_reparses_and_rechecks_only_what_it_touches() {
    let mut h = Harness::new("incremental");
    std::fs::write(h.root.join("fleet.dx"), FLEET).unwrap();
    std::fs::write(h.root.join("other.dx"), "task lonely\n").unwrap();
    h.initialize();
    h.open("mission.dx", MISSION);
    h.open("other.dx", "task lonely\n");
    h.change("mission.dx", 2, &MISSION.replace("map it", "map all of it"));
    let work = h.server.analysis.work;
    assert_eq!((work.parsed, work.reused_parses), (1, 2), "{work:?}");
    // `other.dx` is its own unit and did not change: not checked again.
    assert_eq!((work.checked, work.reused_checks), (1, 1), "{work:?}");
}

#[test]
fn references_resolve_through_imports_and_rename_edits_every_use() {
    let mut fs = MemoryFileSystem::new();
    fs.insert("fleet.dx", FLEET);
    fs.insert("mission.dx", MISSION.replace("eventually explore", "eventually explore and not explore"));
    // A file that does not import the fleet declares its own `survey`.
    fs.insert("elsewhere.dx", "skill survey { takes 1 s }\nrobot r { can survey }\n");
    let roots: Vec<PathBuf> = ["mission.dx", "elsewhere.dx"].iter().map(PathBuf::from).collect();
    let (ws, _) = Workspace::load(&fs, &roots);
    let index = Index::build(&ws);
    let file = |name: &str| {
        (0..ws.sources.len() as u32)
            .map(dexter_compiler::source::FileId)
            .find(|&id| ws.sources.path(id) == Path::new(name))
            .unwrap()
    };
    let (fleet, mission, elsewhere) = (file("fleet.dx"), file("mission.dx"), file("elsewhere.dx"));
    let use_at = ws.sources.get(fleet).text.find("can survey").unwrap() + 5;
    let survey = index.at(fleet, use_at).unwrap();
    assert_eq!(survey.file, fleet);
    let refs = index.references(survey);
    assert_eq!(refs.len(), 2, "the declaration and `can survey` in the fleet only");
    assert!(refs.iter().all(|s| s.file == fleet));
    let other = index.at(elsewhere, ws.sources.get(elsewhere).text.rfind("survey").unwrap()).unwrap();
    assert_eq!(other.file, elsewhere);
    // The task, used twice in the mission.
    let explore = index.resolve(mission, "explore").unwrap();
    let spans = index.references(explore);
    assert_eq!(spans.len(), 3);
    assert!(spans.iter().all(|s| ws.sources.text(*s) == "explore"));
}

#[test]
fn rename_through_the_server_checks_the_new_name() {
    let mut h = Harness::new("rename");
    std::fs::write(h.root.join("fleet.dx"), FLEET).unwrap();
    h.initialize();
    h.open("mission.dx", MISSION);
    let uri = h.uri("fleet.dx");
    let at = |name: &str| json!({ "textDocument": { "uri": uri }, "position": { "line": 0, "character": 8 }, "newName": name });
    let bad = h.request("textDocument/rename", at("not"));
    assert!(Harness::error_code(&bad).is_some());
    let good = h.request("textDocument/rename", at("look"));
    let changes = good.response_result.unwrap()["changes"].clone();
    let edits = changes[&uri].as_array().unwrap();
    assert_eq!(edits.len(), 2);
    assert!(edits.iter().all(|e| e["newText"] == "look"));
}

/// The diagnostics last published, as (file, code, message, range).
fn published(h: &Harness) -> Vec<(String, String, String, Value)> {
    let mut latest: std::collections::BTreeMap<String, Value> = Default::default();
    for m in h.sent.borrow().iter() {
        if let Message::Notification(n) = m
            && n.method == "textDocument/publishDiagnostics"
        {
            latest.insert(n.params["uri"].as_str().unwrap().to_string(), n.params["diagnostics"].clone());
        }
    }
    let mut out = Vec::new();
    for (uri, diagnostics) in latest {
        for d in diagnostics.as_array().unwrap() {
            let code = d["code"].as_str().unwrap().to_string();
            out.push((uri.clone(), code, d["message"].as_str().unwrap().to_string(), d["range"].clone()));
        }
    }
    out.sort_by(|a, b| format!("{a:?}").cmp(&format!("{b:?}")));
    out
}

#[test]
fn diagnostics_are_those_of_check_json_on_the_shipped_missions() {
    let mut h = Harness::new("same-as-check");
    let missions = Path::new(env!("CARGO_MANIFEST_DIR")).join("../missions");
    let mut files = Vec::new();
    for dir in ["", "fleets", "examples"] {
        for entry in std::fs::read_dir(missions.join(dir)).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "dx") {
                files.push(Path::new(dir).join(path.file_name().unwrap()));
            }
        }
    }
    files.sort();
    // Mistakes after non-ASCII text, in a mission and in a fleet it imports.
    let break_text = |name: &Path, text: String| match name.to_str() {
        Some("industrial_emergency.dx") => {
            text.replacen("task explore", "task explore \"é𝄞\" task explore", 1)
        }
        Some("fleets/arctic.dx") => {
            text.replacen("takes", "// ünïcode 🧊\n    takes 3 parsecs\n    takes", 1)
        }
        Some("examples/hello.dx") => text.replacen("can survey", "can survey, «survey»", 1),
        _ => text,
    };
    std::fs::create_dir_all(h.root.join("fleets")).unwrap();
    std::fs::create_dir_all(h.root.join("examples")).unwrap();
    for name in &files {
        let text = break_text(name, std::fs::read_to_string(missions.join(name)).unwrap());
        std::fs::write(h.root.join(name), text).unwrap();
    }
    h.initialize();
    let roots: Vec<PathBuf> =
        files.iter().filter(|f| !f.starts_with("fleets")).map(|f| h.root.join(f)).collect();
    for root in &roots {
        let name = root.strip_prefix(&h.root).unwrap().to_str().unwrap().to_string();
        h.open(&name, &std::fs::read_to_string(root).unwrap());
    }
    let outcome = dexter_compiler::check_files(&dexter_compiler::workspace::DiskFileSystem, &roots);
    assert!(outcome.diagnostics.len() >= 3, "{:?}", outcome.diagnostics);
    let document =
        dexter_compiler::json_report::document(&outcome.workspace.sources, &outcome.diagnostics, &[]);
    let json = serde_json::to_value(&document).unwrap();
    let mut expected = Vec::new();
    for d in json["diagnostics"].as_array().unwrap() {
        let path = Path::new(d["file"].as_str().unwrap());
        let text = std::fs::read_to_string(path).unwrap();
        let lines = dexter_lsp::position::LineIndex::new(&text);
        let at = |key: &str| lines.position(&text, d["range"][key].as_u64().unwrap() as usize);
        let (start, end) = (at("start"), at("end"));
        let range = json!({ "start": { "line": start.line, "character": start.character },
                            "end": { "line": end.line, "character": end.character } });
        let uri = dexter_lsp::uri::from_path(path).unwrap().as_str().to_string();
        expected.push((
            uri,
            d["code"].as_str().unwrap().to_string(),
            d["message"].as_str().unwrap().to_string(),
            range,
        ));
    }
    expected.sort_by(|a, b| format!("{a:?}").cmp(&format!("{b:?}")));
    assert_eq!(published(&h), expected);
}

#[test]
fn a_burst_of_edits_is_analysed_once_and_requests_see_the_latest() {
    let (server, client) = lsp_server::Connection::memory();
    let debounce = Duration::from_millis(200);
    let thread = std::thread::spawn(move || Server::serve(&server, debounce));
    let root = std::env::temp_dir().join(format!("dexter-lsp-burst-{}", std::process::id()));
    let uri = dexter_lsp::uri::from_path(&root.join("m.dx")).unwrap().as_str().to_string();
    let send = |m: Message| client.sender.send(m).unwrap();
    send(Request::new(RequestId::from(1), "initialize".into(), json!({ "capabilities": {} })).into());
    send(Notification::new("initialized".into(), json!({})).into());
    let open =
        json!({ "textDocument": { "uri": uri, "languageId": "dexter", "version": 0, "text": "task t\n" } });
    send(Notification::new("textDocument/didOpen".into(), open).into());
    for version in 1..=20 {
        let text = format!("task t{version} \"version {version}\"\n");
        let change = json!({ "textDocument": { "uri": uri, "version": version }, "contentChanges": [{ "text": text }] });
        send(Notification::new("textDocument/didChange".into(), change).into());
    }
    // Asked at once, before the burst's quiet time: answered for version 20.
    let hover = json!({ "textDocument": { "uri": uri }, "position": { "line": 0, "character": 6 } });
    send(Request::new(RequestId::from(2), "textDocument/hover".into(), hover).into());
    let mut published = Vec::new();
    let answer = loop {
        match client.receiver.recv_timeout(Duration::from_secs(10)).unwrap() {
            Message::Response(r) if r.id == RequestId::from(2) => break r,
            Message::Notification(n) if n.method == "textDocument/publishDiagnostics" => {
                published.push(n.params["version"].clone())
            }
            _ => {}
        }
    };
    let hover = answer.response_result.unwrap();
    assert!(hover["contents"]["value"].as_str().unwrap().contains("version 20"), "{hover}");
    // Opening, at most one lone edit, and the rest of the burst together.
    assert!(published.len() <= 3, "{published:?}");
    assert_eq!(published.last(), Some(&json!(20)));
    send(Request::new(RequestId::from(3), "shutdown".into(), json!(null)).into());
    send(Notification::new("exit".into(), json!(null)).into());
    assert_eq!(thread.join().unwrap(), 0);
}
