//! End-to-end tests of run recordings: `dexterc run --record FILE.mcap` on
//! scenario I, read back here with the `mcap` crate (every channel there,
//! Foxglove's scene messages well formed, the run log whole), and
//! `dexterc explain` on the recording, whole and cut short.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::Output;

use serde_json::Value;

mod common;

fn dexterc(args: &[&str]) -> Output {
    common::dexterc_in(Path::new(env!("CARGO_MANIFEST_DIR")), args, &[])
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

#[test]
fn a_recording_holds_every_channel_and_explains_like_the_log() {
    let dir = common::Scratch::new("scenario-i");
    let (log, recording) = (dir.join("run.jsonl"), dir.join("run.mcap"));
    let out = dexterc(&[
        "run",
        "missions/industrial_emergency.dx",
        "--seed",
        "7",
        "--log",
        log.to_str().unwrap(),
        "--record",
        recording.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let bytes = std::fs::read(&recording).unwrap();
    let mut topics: BTreeMap<String, Vec<Value>> = BTreeMap::new();
    let mut schemas: BTreeMap<String, String> = BTreeMap::new();
    let mut last_time = 0;
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        assert_eq!(message.channel.message_encoding, "json");
        let schema = message.channel.schema.as_ref().expect("every channel has a schema");
        assert_eq!(schema.encoding, "jsonschema");
        serde_json::from_slice::<Value>(&schema.data).expect("the schema is JSON");
        schemas.insert(message.channel.topic.clone(), schema.name.clone());
        assert!(message.log_time >= last_time || message.channel.topic == "/dexter/task_dag");
        last_time = last_time.max(message.log_time);
        topics
            .entry(message.channel.topic.clone())
            .or_default()
            .push(serde_json::from_slice(&message.data).unwrap());
    }
    for topic in [
        "/dexter/log",
        "/dexter/events",
        "/dexter/task_dag",
        "/dexter/layered_dag",
        "/dexter/metrics",
        "/scene",
    ] {
        assert!(topics.contains_key(topic), "no {topic} in {:?}", topics.keys());
    }
    assert_eq!(schemas["/scene"], "foxglove.SceneUpdate");
    // The run log, entry for entry.
    let lines: Vec<Value> =
        std::fs::read_to_string(&log).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(topics["/dexter/log"], lines);
    assert_eq!(topics["/dexter/metrics"].last().unwrap(), &lines.last().unwrap()["metrics"]);
    // A plan channel per robot that was given work.
    let planned: BTreeSet<&str> = lines
        .iter()
        .filter_map(|e| e["plan"]["robots"].as_array())
        .flatten()
        .map(|r| r["robot"].as_str().unwrap())
        .collect();
    assert!(planned.len() >= 6, "{planned:?}");
    for robot in &planned {
        assert!(topics.contains_key(&format!("/dexter/plan/{robot}")), "no plan channel for {robot}");
    }
    // The scene: every robot as an entity, the features found, a path per robot.
    let last_scene = topics["/scene"].last().unwrap();
    let ids: BTreeSet<&str> =
        last_scene["entities"].as_array().unwrap().iter().map(|e| e["id"].as_str().unwrap()).collect();
    for robot in lines[0]["robots"].as_array().unwrap() {
        let robot = robot.as_str().unwrap();
        assert!(ids.contains(format!("robot/{robot}").as_str()), "{robot} missing from {ids:?}");
        assert!(ids.contains(format!("path/{robot}").as_str()));
    }
    for feature in ["fire_a", "fire_b", "victim_a", "leak_a", "sand_heap_a"] {
        assert!(ids.contains(format!("feature/{feature}").as_str()), "{feature} missing from {ids:?}");
    }
    let lost = last_scene["entities"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["id"] == "robot/firefighting_ugv_2")
        .unwrap();
    assert!(lost["metadata"].as_array().unwrap().iter().any(|m| m["key"] == "state" && m["value"] == "lost"));
    for entity in last_scene["entities"].as_array().unwrap() {
        assert_eq!(entity["frame_id"], "map");
        for cube in entity["cubes"].as_array().unwrap() {
            assert!(cube["pose"]["position"]["x"].is_f64() && cube["size"]["x"].as_f64().unwrap() > 0.0);
        }
    }
    // The robots move: some robot's pose differs between the first and last scene.
    let pose = |scene: &Value, id: &str| {
        scene["entities"]
            .as_array()
            .unwrap()
            .iter()
            .find(|e| e["id"] == id)
            .map(|e| e["cubes"][0]["pose"]["position"].clone())
    };
    let first_scene = &topics["/scene"][0];
    assert!(
        ids.iter()
            .filter(|id| id.starts_with("robot/"))
            .any(|id| pose(first_scene, id) != pose(last_scene, id)),
        "nobody moved"
    );
    // explain reads the recording as it reads the log.
    let from_log = dexterc(&["explain", log.to_str().unwrap()]);
    let from_recording = dexterc(&["explain", recording.to_str().unwrap()]);
    assert!(from_recording.status.success(), "{}", text(&from_recording.stderr));
    assert_eq!(text(&from_recording.stdout), text(&from_log.stdout));
    // Cut short (the run killed while writing), it still explains, with a note.
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let shown = dexterc(&["explain", cut.to_str().unwrap()]);
    assert!(shown.status.success(), "{}", text(&shown.stderr));
    assert!(text(&shown.stdout).contains("what each robot did"));
    assert!(text(&shown.stderr).contains("the recording ends early"), "{}", text(&shown.stderr));
    // Not a recording at all.
    std::fs::write(&cut, b"\x89MCAP0\r\nnonsense").unwrap();
    let shown = dexterc(&["explain", cut.to_str().unwrap()]);
    assert_eq!(shown.status.code(), Some(2));
}

#[test]
fn every_run_is_recorded_unless_told_not_to() {
    let dir = common::Scratch::new("default");
    let runs = dir.join("runs");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let run = |extra: &[&str], folder: &Path| {
        let mut args = vec!["run", "missions/industrial_emergency.dx"];
        args.extend_from_slice(extra);
        common::dexterc_in(root, &args, &[("DEXTER_RUNS", folder)])
    };
    let recordings = || {
        let mut names: Vec<String> = std::fs::read_dir(&runs)
            .map(|entries| entries.map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect())
            .unwrap_or_default();
        names.sort();
        names
    };
    let out = run(&[], &runs);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let names = recordings();
    assert_eq!(names.len(), 1, "{names:?}");
    let name = &names[0];
    // industrial_emergency-YYYYMMDD-HHMMSS.mcap
    assert!(name.starts_with("industrial_emergency-") && name.ends_with(".mcap"), "{name}");
    assert_eq!(name.len(), "industrial_emergency-".len() + 15 + ".mcap".len(), "{name}");
    let path = runs.join(name);
    assert!(text(&out.stderr).contains(&format!("recorded: {}", path.display())), "{}", text(&out.stderr));
    let bytes = std::fs::read(&path).unwrap();
    let topics: BTreeSet<String> =
        mcap::MessageStream::new(&bytes).unwrap().map(|m| m.unwrap().channel.topic.clone()).collect();
    for topic in ["/dexter/log", "/scene", "/dexter/task_dag", "/dexter/events"] {
        assert!(topics.contains(topic), "{topic} missing from {topics:?}");
    }
    let shown = dexterc(&["explain", path.to_str().unwrap()]);
    assert!(shown.status.success(), "{}", text(&shown.stderr));
    // The next run gets a file of its own (numbered within the same second).
    assert!(run(&[], &runs).status.success());
    assert_eq!(recordings().len(), 2);
    // --no-record writes none; with --record as well it is a usage error.
    let out = run(&["--no-record"], &runs);
    assert!(out.status.success());
    assert!(!text(&out.stderr).contains("recorded:"));
    assert_eq!(recordings().len(), 2);
    let out = run(&["--no-record", "--record", dir.join("x.mcap").to_str().unwrap()], &runs);
    assert_eq!(out.status.code(), Some(2));
    // A runs folder that cannot be made: the run goes on, unrecorded, with a warning.
    let blocker = dir.join("a-file");
    std::fs::write(&blocker, "").unwrap();
    let out = run(&[], &blocker.join("runs"));
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(text(&out.stderr).contains("warning: not recording this run"), "{}", text(&out.stderr));
}

#[test]
fn live_serves_foxglove_websocket_clients_as_the_run_goes() {
    use tungstenite::client::IntoClientRequest;
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let address = format!("127.0.0.1:{port}");
    let mut run = std::process::Command::new(env!("CARGO_BIN_EXE_dexterc"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("DEXTER_RUNS", common::runs_folder())
        .args([
            "run",
            "missions/industrial_emergency.dx",
            "--pace",
            "20",
            "--until",
            "100",
            "--live",
            &address,
        ])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let url = format!("ws://{address}");
    let request = |subprotocol: Option<&str>| {
        let mut request = url.as_str().into_client_request().unwrap();
        if let Some(p) = subprotocol {
            request.headers_mut().insert("sec-websocket-protocol", p.parse().unwrap());
        }
        request
    };
    let began = std::time::Instant::now();
    let mut socket = loop {
        match tungstenite::connect(request(Some("foxglove.websocket.v1"))) {
            Ok((socket, response)) => {
                assert_eq!(response.headers()["sec-websocket-protocol"], "foxglove.websocket.v1");
                break socket;
            }
            Err(_) if began.elapsed() < std::time::Duration::from_secs(30) => {
                std::thread::sleep(std::time::Duration::from_millis(50))
            }
            Err(e) => panic!("no live server: {e}"),
        }
    };
    // Without Foxglove's subprotocol, the handshake is refused.
    assert!(tungstenite::connect(request(None)).is_err());
    let mut channels: BTreeMap<String, u64> = BTreeMap::new();
    let mut info = None;
    while !(channels.contains_key("/scene") && channels.contains_key("/dexter/log")) {
        if let tungstenite::Message::Text(text) = socket.read().unwrap() {
            {
                let op: Value = serde_json::from_str(text.as_str()).unwrap();
                match op["op"].as_str().unwrap() {
                    "serverInfo" => info = Some(op),
                    "advertise" => {
                        for c in op["channels"].as_array().unwrap() {
                            assert_eq!(c["encoding"], "json");
                            assert_eq!(c["schemaEncoding"], "jsonschema");
                            serde_json::from_str::<Value>(c["schema"].as_str().unwrap()).unwrap();
                            channels
                                .insert(c["topic"].as_str().unwrap().to_string(), c["id"].as_u64().unwrap());
                        }
                    }
                    other => panic!("unexpected op {other}"),
                }
            }
        }
    }
    assert!(info.is_some_and(|i| i["name"].as_str().unwrap().starts_with("dexterc")));
    let subscribe = serde_json::json!({"op": "subscribe", "subscriptions": [
        {"id": 7, "channelId": channels["/scene"]}, {"id": 8, "channelId": channels["/dexter/log"]},
    ]});
    socket.send(tungstenite::Message::text(subscribe.to_string())).unwrap();
    let (mut scenes, mut entries) = (0, 0);
    let mut last_time = 0u64;
    while scenes < 3 || entries < 3 {
        let tungstenite::Message::Binary(bytes) = socket.read().unwrap() else { continue };
        assert_eq!(bytes[0], 1, "a message frame");
        let subscription = u32::from_le_bytes(bytes[1..5].try_into().unwrap());
        let time = u64::from_le_bytes(bytes[5..13].try_into().unwrap());
        let payload: Value = serde_json::from_slice(&bytes[13..]).unwrap();
        match subscription {
            7 => {
                assert!(payload["entities"].is_array());
                scenes += 1;
                assert!(time >= last_time || scenes == 1, "scene times go forward");
                last_time = time;
            }
            8 => {
                assert!(payload["entry"].is_string());
                entries += 1;
            }
            other => panic!("a message for subscription {other}, never asked for"),
        }
    }
    let _ = socket.close(None);
    let _ = run.kill();
    let _ = run.wait();
}
