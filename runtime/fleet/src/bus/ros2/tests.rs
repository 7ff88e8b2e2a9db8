//! The `.msg` files are the contract with robots written in C++ or Python:
//! these tests read them and decode our structs' CDR bytes by them alone,
//! with a reader of their own, so a field out of order, of the wrong type
//! or missing fails here and not on a robot.

use std::collections::BTreeMap;
use std::path::Path;

use byteorder::LittleEndian;
use serde::Serialize;
use serde_json::{Value, json};

use super::msgs;
use crate::protocol::{self, SCHEMA, WireCommand, WireDetection, WireRefusal, WireState, WireSubtask};

/// Each message of the package: its fields' types and names, in order.
fn package() -> BTreeMap<String, Vec<(String, String)>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("dexter_msgs/msg");
    let mut types = BTreeMap::new();
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_stem().unwrap().to_str().unwrap().to_string();
        let mut fields = Vec::new();
        for line in std::fs::read_to_string(&path).unwrap().lines() {
            let line = line.split('#').next().unwrap().trim();
            if line.is_empty() || line.contains('=') {
                continue; // a comment or a constant
            }
            let mut words = line.split_whitespace();
            let (kind, field) = (words.next().unwrap(), words.next().unwrap());
            assert!(words.next().is_none(), "{name}: `{line}` has a default value");
            fields.push((kind.to_string(), field.to_string()));
        }
        types.insert(name, fields);
    }
    types
}

/// Plain little-endian CDR, read by the `.msg` description.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take(&mut self, size: usize, align: usize) -> &[u8] {
        self.at = self.at.next_multiple_of(align);
        let slice = &self.bytes[self.at..self.at + size];
        self.at += size;
        slice
    }

    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take(4, 4).try_into().unwrap())
    }

    fn value(&mut self, kind: &str, types: &BTreeMap<String, Vec<(String, String)>>) -> Value {
        if let Some(element) = kind.strip_suffix("[]") {
            let n = self.u32();
            return Value::Array((0..n).map(|_| self.value(element, types)).collect());
        }
        match kind {
            "bool" => json!(self.take(1, 1)[0] != 0),
            "uint8" => json!(self.take(1, 1)[0]),
            "uint64" => json!(u64::from_le_bytes(self.take(8, 8).try_into().unwrap())),
            "float64" => json!(f64::from_le_bytes(self.take(8, 8).try_into().unwrap())),
            "string" => {
                let n = self.u32() as usize;
                let bytes = self.take(n, 1);
                assert_eq!(bytes.last(), Some(&0), "a CDR string ends in NUL");
                json!(std::str::from_utf8(&bytes[..n - 1]).unwrap())
            }
            message => {
                let fields =
                    types.get(message).unwrap_or_else(|| panic!("no type `{message}` in dexter_msgs"));
                let mut object = serde_json::Map::new();
                for (kind, name) in fields {
                    object.insert(name.clone(), self.value(kind, types));
                }
                Value::Object(object)
            }
        }
    }
}

/// `message` encoded as ros2-client encodes it, read back by `kind`'s file.
fn read_back<M: Serialize>(message: &M, kind: &str) {
    let types = package();
    let bytes = cdr_encoding::to_vec::<M, LittleEndian>(message).unwrap();
    let mut reader = Reader { bytes: &bytes, at: 0 };
    let read = reader.value(kind, &types);
    assert_eq!(reader.at, bytes.len(), "{kind}: bytes left over");
    assert_eq!(read, serde_json::to_value(message).unwrap(), "{kind} read by its .msg file");
}

fn sample_status() -> protocol::Status {
    protocol::Status {
        schema: SCHEMA.into(),
        run: "r1".into(),
        robot: "uav_1".into(),
        agent: "a7".into(),
        time: 12.5,
        pose: Some([3.25, -1.5]),
        subtasks: vec![
            WireSubtask { name: "fly:s1".into(), state: WireState::Running, delay: 2.0 },
            WireSubtask { name: "fly:s0".into(), state: WireState::Failed, delay: 0.0 },
        ],
        detections: vec![WireDetection {
            kind: "fire".into(),
            id: "fire_3".into(),
            position: [10.0, 20.5],
            attributes: [("severity".to_string(), json!(2))].into(),
            by: "uav_1".into(),
        }],
        failed: true,
        refused: vec![WireRefusal {
            command: WireCommand::Start { subtask: "swim".into() },
            why: "no".into(),
        }],
    }
}

#[test]
fn every_message_reads_back_by_its_msg_file() {
    let commands = protocol::Commands {
        schema: SCHEMA.into(),
        run: "r1".into(),
        seq: 7,
        time: 3.5,
        commands: vec![
            WireCommand::MoveTo { x: 1.5, y: -2.0 },
            WireCommand::Start { subtask: "extinguish:s3".into() },
            WireCommand::Stop,
        ],
    };
    read_back(&msgs::Plan::from_commands(&commands), "Plan");
    read_back(&msgs::Status::from_status(&sample_status()), "Status");
    let announcement = protocol::RunAnnouncement {
        schema: SCHEMA.into(),
        run: "r1".into(),
        mission: "industrial_emergency".into(),
        robots: vec!["uav_1".into(), "ugv_2".into()],
        pace: 25.0,
        started_ms: Some(1_766_000_000_000),
        scenario: json!({"schema": "dexter-scenario/1", "seed": 4}),
        ended: false,
    };
    read_back(&msgs::Run::from_announcement(&announcement), "Run");
    // Every file is used by a message.
    let used = ["Command", "Detection", "Plan", "Refusal", "Run", "Status", "SubtaskState"];
    assert_eq!(package().keys().collect::<Vec<_>>(), used);
}

#[test]
fn messages_survive_the_translation_and_bad_ones_say_why() {
    let status = sample_status();
    assert_eq!(msgs::Status::from_status(&status).to_status(), Ok(status.clone()));
    let before = protocol::Status { pose: None, failed: false, ..status };
    assert_eq!(msgs::Status::from_status(&before).to_status(), Ok(before.clone()));

    let mut old = msgs::Status::from_status(&before);
    old.schema = "dexter-fleet/0".into();
    assert!(old.to_status().unwrap_err().0.contains("dexter-fleet/0"));
    let mut odd = msgs::Status::from_status(&before);
    odd.subtasks[0].state = 9;
    assert!(odd.to_status().unwrap_err().0.contains("subtask state 9"));
    let mut plan = msgs::Plan {
        schema: SCHEMA.into(),
        run: "r".into(),
        seq: 1,
        time: 0.0,
        commands: vec![msgs::Command { kind: 5, x: 0.0, y: 0.0, subtask: String::new() }],
    };
    assert!(plan.to_commands().unwrap_err().0.contains("command kind 5"));
    plan.commands[0].kind = msgs::STOP;
    assert_eq!(plan.to_commands().unwrap().commands, [WireCommand::Stop]);
    let mut run = msgs::Run {
        schema: SCHEMA.into(),
        run: "r".into(),
        mission: "m".into(),
        robots: vec![],
        pace: 1.0,
        started_ms: 0,
        scenario_json: "{".into(),
        ended: false,
    };
    assert!(run.to_announcement().unwrap_err().0.contains("scenario_json"));
    run.scenario_json = "{}".into();
    assert_eq!(run.to_announcement().unwrap().started_ms, None, "0 is not started");
}

/// What a C++ or Python node on `rmw_zenoh` hears of a plan: it subscribes
/// on the key with the hash its own build computed from `Plan.msg`, reads
/// the payload as CDR by the file, and the attachment as `rmw_zenoh` writes
/// it (sequence numbers counting up from 1, source time, publisher id).
#[test]
fn plans_go_out_on_the_key_a_ros_node_hears_with_its_attachment() {
    use std::time::{Duration, Instant};

    use zenoh::Wait;

    use super::type_hash;
    use crate::bus::Bus;

    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut planner = super::ZenohRosBus::open(7, std::slice::from_ref(&endpoint), &[]).unwrap();
    planner.watch_robots("toy", &["a".into()]).unwrap();

    let node = zenoh::open(crate::bus::zenoh_config(&[], &[endpoint]).unwrap()).wait().unwrap();
    let key = format!(
        "7/dexter/toy/a/plan/dexter_msgs::msg::dds_::Plan_/{}",
        type_hash::dexter_msgs("Plan").unwrap()
    );
    let heard = node.declare_subscriber(&key).wait().unwrap();

    // Whatever goes out on the topic, under any hash.
    let any_hash =
        node.declare_subscriber("7/dexter/toy/a/plan/dexter_msgs::msg::dds_::Plan_/*").wait().unwrap();

    let commands = protocol::Commands {
        schema: SCHEMA.into(),
        run: "r1".into(),
        seq: 1,
        time: 3.5,
        commands: vec![WireCommand::MoveTo { x: 1.5, y: -2.0 }],
    };
    // Routes between two sessions take a moment: send until one is heard.
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut sent = 0;
    let sample = loop {
        planner.send_commands("toy", "a", &commands).unwrap();
        sent += 1;
        if let Some(sample) = heard.recv_timeout(Duration::from_millis(100)).unwrap() {
            break sample;
        }
        assert!(Instant::now() < deadline, "no plan heard on {key}");
    };
    let payload = sample.payload().to_bytes();
    assert_eq!(payload[..4], [0, 1, 0, 0], "the CDR header: plain, little-endian");
    let types = package();
    let mut reader = Reader { bytes: &payload[4..], at: 0 };
    assert_eq!(
        reader.value("Plan", &types),
        serde_json::to_value(msgs::Plan::from_commands(&commands)).unwrap()
    );
    assert_eq!(reader.at, payload.len() - 4, "bytes left over");

    let attachment = |sample: &zenoh::sample::Sample| {
        let mut read = zenoh_ext::ZDeserializer::new(sample.attachment().expect("an attachment"));
        let seq = read.deserialize::<i64>().unwrap();
        let time = read.deserialize::<i64>().unwrap();
        let gid = read.deserialize::<[u8; 16]>().unwrap();
        assert!(read.done(), "attachment bytes left over");
        (seq, time, gid)
    };
    let (first, time, gid) = attachment(&sample);
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as i64;
    assert!((0..10_000_000_000).contains(&(now - time)), "source time {time} is not about now ({now})");
    assert_ne!(gid, [0; 16]);
    assert!((1..=sent).contains(&first));
    // Two more, heard in order, each numbered one more than the last.
    for _ in 0..2 {
        planner.send_commands("toy", "a", &commands).unwrap();
        sent += 1;
    }
    let mut last = first;
    while last < sent {
        let sample = heard.recv_timeout(Duration::from_secs(5)).unwrap().expect("the plans sent last");
        let (seq, _, same) = attachment(&sample);
        assert_eq!((seq, same), (last + 1, gid), "numbered one by one, from one publisher");
        last = seq;
    }
    // Nothing went out under another hash (ros2-client's placeholder).
    while let Ok(Some(sample)) = any_hash.try_recv() {
        assert_eq!(sample.key_expr().as_str(), key);
    }

    // The node sees the publisher in the graph under the same hash, reliable
    // and keeping all (rmw_zenoh's QoS string: reliability, durability,
    // history and depth, ...), and no entry with another hash.
    let entries: Vec<String> = node
        .liveliness()
        .get("@ros2_lv/7/**")
        .wait()
        .unwrap()
        .iter()
        .filter_map(|reply| reply.result().ok().map(|s| s.key_expr().to_string()))
        .collect();
    // So does the planner's subscription to the robot's status.
    for (code, leaf, kind) in [("MP", "plan", "Plan"), ("MS", "status", "Status")] {
        let on_topic: Vec<&String> = entries
            .iter()
            .filter(|k| k.contains(&format!("/{code}/")) && k.contains(&format!("%a%{leaf}/")))
            .collect();
        let hash = type_hash::dexter_msgs(kind).unwrap();
        assert_eq!(on_topic.len(), 1, "{entries:?}");
        if code == "MP" {
            // The messages name their publisher as rmw_zenoh does: by its entry.
            assert_eq!(gid, xxhash_rust::xxh3::xxh3_128(on_topic[0].as_bytes()).to_le_bytes(), "gid");
        }
        assert!(
            on_topic[0].contains(&format!("/dexter_msgs::msg::dds_::{kind}_/{hash}/::2,")),
            "{}",
            on_topic[0]
        );
    }
}

#[test]
fn payloads_are_read_in_the_byte_order_their_header_names() {
    let plan = msgs::Plan {
        schema: SCHEMA.into(),
        run: "r".into(),
        seq: 3,
        time: 1.25,
        commands: vec![msgs::Command { kind: msgs::START, x: 0.5, y: 2.0, subtask: "fly:s1".into() }],
    };
    let mut little = vec![0, 1, 0, 0];
    little.extend(cdr_encoding::to_vec::<_, LittleEndian>(&plan).unwrap());
    let mut big = vec![0, 0, 0, 0];
    big.extend(cdr_encoding::to_vec::<_, byteorder::BigEndian>(&plan).unwrap());
    assert_ne!(little[4..], big[4..]);
    assert_eq!(super::rmw_zenoh::from_cdr::<msgs::Plan>(&little), Ok(plan.clone()));
    assert_eq!(super::rmw_zenoh::from_cdr::<msgs::Plan>(&big), Ok(plan));
    for bad in [&[0u8, 1][..], &[7, 7, 0, 0, 1], &little[..little.len() - 3]] {
        assert!(
            super::rmw_zenoh::from_cdr::<msgs::Plan>(bad).unwrap_err().contains("CDR deserialization"),
            "{bad:?}"
        );
    }
}

/// A message under another type hash is another version of the type: it is
/// dropped with both hashes named, not read. Under ours or ros2-client's
/// placeholder it is heard. A planner of many robots starts (its graph
/// lookups stay on each topic's few entries, however many the session has).
#[test]
fn a_message_of_another_version_is_dropped_and_many_robots_are_watched() {
    use std::time::{Duration, Instant};

    use zenoh::Wait;

    use super::type_hash;
    use crate::bus::{Bus, Heard};

    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut planner = super::ZenohRosBus::open(3, std::slice::from_ref(&endpoint), &[]).unwrap();
    let robots: Vec<String> = (0..150).map(|r| format!("r{r}")).collect();
    planner.watch_robots("toy", &robots).unwrap();
    let node = zenoh::open(crate::bus::zenoh_config(&[], &[endpoint]).unwrap()).wait().unwrap();
    let status = msgs::Status::from_status(&sample_status());
    let mut payload = vec![0, 1, 0, 0];
    payload.extend(cdr_encoding::to_vec::<_, LittleEndian>(&status).unwrap());
    let ours = type_hash::dexter_msgs("Status").unwrap();
    let other = format!("RIHS01_{}", "ab".repeat(32));
    let on = |hash: &str| format!("3/dexter/toy/r7/status/dexter_msgs::msg::dds_::Status_/{hash}");
    let deadline = Instant::now() + Duration::from_secs(10);
    let (mut dropped, mut heard) = (None, false);
    while (dropped.is_none() || !heard) && Instant::now() < deadline {
        for hash in [&other, &ours] {
            node.put(on(hash), payload.clone()).wait().unwrap();
        }
        std::thread::sleep(Duration::from_millis(50));
        for h in planner.take() {
            match h {
                Heard::Dropped { on, why } if on == "/dexter/toy/r7/status" => dropped = Some(why),
                Heard::Status { robot, .. } if robot == "r7" => heard = true,
                _ => {}
            }
        }
    }
    let why = dropped.expect("the other version was not dropped");
    assert!(why.contains(&other) && why.contains(&ours), "{why}");
    assert!(heard, "our version was not heard");
}
