//! Run recordings as MCAP (`dexterc run --record FILE.mcap`), which
//! Foxglove opens, and the same channels served live (`--live`): the map as `foxglove.SceneUpdate` messages (robots,
//! features found, each robot's planned path), each robot's plan, the task
//! DAG and the layered DAG, the events and the metrics, all JSON-encoded,
//! and the whole run log on `/dexter/log`, from which `dexterc explain`
//! reads a recording back. Message times are simulated time.
//!
//! The scene carries what changed since the last one, and the whole map
//! once a simulated minute. The file is written in uncompressed chunks of
//! 1 MiB, indexed; a run killed midway leaves a recording that reads up to
//! its last whole chunk.

use std::cell::RefCell;
use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::rc::Rc;

use dexter_runtime::run::journal::{Entry, RobotPlan};
use dexter_runtime::run::world::{Command, Observations, Saved, World, WorldError};
use serde_json::{Value, json};

/// The run log's topic: one message per `dexter-run/1` entry.
pub const LOG_TOPIC: &str = "/dexter/log";
pub const SCENE_TOPIC: &str = "/scene";
const FRAME: &str = "map";

/// A recording being written.
pub struct Recorder {
    /// The MCAP file, when recording to one.
    writer: Option<mcap::Writer<BufWriter<File>>>,
    /// The live server (`--live`), when serving.
    live: Option<crate::live::Server>,
    channels: BTreeMap<String, u16>,
    schemas: BTreeMap<&'static str, u16>,
    /// Each schema's text, worked out once.
    schema_texts: BTreeMap<&'static str, String>,
    sequence: u32,
    robot_types: BTreeMap<String, String>,
    poses: BTreeMap<String, [f64; 2]>,
    lost: Vec<String>,
    features: BTreeMap<String, (String, [f64; 2])>,
    plans: BTreeMap<String, RobotPlan>,
    /// Simulated time of the last scene and of the last whole one; what
    /// changed since the last (a scene carries only that, and the whole map
    /// once a minute, so long runs stay small).
    last_scene: f64,
    last_full: f64,
    dirty_robots: BTreeSet<String>,
    dirty_features: BTreeSet<String>,
    now: f64,
    error: Option<String>,
}

/// A recorder shared by the run's journal and its world.
pub type Shared = Rc<RefCell<Recorder>>;

impl Recorder {
    /// Creates the file. `robots` are (id, type, start); `features` those known
    /// before the run (id, kind, position); `task_dag` the task DAG's JSON.
    pub fn create(
        path: Option<&Path>,
        live: Option<crate::live::Server>,
        robots: &[(String, String, [f64; 2])],
        features: &[(String, String, [f64; 2])],
        task_dag: &Value,
    ) -> Result<Recorder, String> {
        let writer = match path {
            Some(path) => {
                let file =
                    File::create(path).map_err(|e| format!("cannot write `{}`: {e}", path.display()))?;
                // Uncompressed chunks of 1 MiB: an indexed file (Foxglove seeks in it), and a
                // run killed midway loses only the chunk it was filling.
                let writer = mcap::WriteOptions::new()
                    .use_chunks(true)
                    .chunk_size(Some(1 << 20))
                    .compression(None)
                    .profile("")
                    .library(concat!("dexterc ", env!("CARGO_PKG_VERSION")))
                    .create(BufWriter::new(file))
                    .map_err(|e| format!("cannot write `{}`: {e}", path.display()))?;
                Some(writer)
            }
            None => None,
        };
        let mut recorder = Recorder {
            writer,
            live,
            channels: BTreeMap::new(),
            schemas: BTreeMap::new(),
            schema_texts: BTreeMap::new(),
            sequence: 0,
            robot_types: robots.iter().map(|(id, kind, _)| (id.clone(), kind.clone())).collect(),
            poses: robots.iter().map(|(id, _, at)| (id.clone(), *at)).collect(),
            lost: Vec::new(),
            features: features.iter().map(|(id, kind, at)| (id.clone(), (kind.clone(), *at))).collect(),
            plans: BTreeMap::new(),
            last_scene: f64::NEG_INFINITY,
            last_full: f64::NEG_INFINITY,
            dirty_robots: BTreeSet::new(),
            dirty_features: BTreeSet::new(),
            now: 0.0,
            error: None,
        };
        recorder.write("/dexter/task_dag", "dexter.TaskDag", 0.0, task_dag);
        recorder.scene(0.0, true);
        Ok(recorder)
    }

    pub fn shared(self) -> Shared {
        Rc::new(RefCell::new(self))
    }

    /// One run log entry: on the log topic, and what it holds on its own topics.
    pub fn entry(&mut self, entry: &Entry) {
        let t = entry.time();
        self.now = self.now.max(t);
        self.write(LOG_TOPIC, "dexter.RunLogEntry", t, &serde_json::to_value(entry).unwrap_or(Value::Null));
        match entry {
            Entry::Events { events, plan, layered_dag, .. } => {
                self.write("/dexter/events", "dexter.Events", t, &json!({ "t": t, "events": events }));
                if let Some(layered) = layered_dag {
                    self.write("/dexter/layered_dag", "dexter.LayeredDag", t, layered);
                }
                if let Some(plan) = plan {
                    for robot in &plan.robots {
                        let topic = format!("/dexter/plan/{}", robot.robot);
                        let message = json!({ "t": t, "makespan": plan.makespan, "entries": robot.entries });
                        self.write(&topic, "dexter.RobotPlan", t, &message);
                        self.plans.insert(robot.robot.clone(), robot.clone());
                        self.dirty_robots.insert(robot.robot.clone());
                    }
                }
            }
            Entry::End { metrics, .. } => {
                self.write(
                    "/dexter/metrics",
                    "dexter.Metrics",
                    t,
                    &serde_json::to_value(metrics).unwrap_or_default(),
                );
                self.scene(t, true);
            }
            _ => {}
        }
    }

    /// A world step: poses, finds and failures, and the scene at most once
    /// a simulated second.
    pub fn observed(&mut self, observations: &Observations) {
        let t = observations.time;
        self.now = self.now.max(t);
        for (robot, pose) in &observations.poses {
            if self.poses.insert(robot.clone(), *pose) != Some(*pose) {
                self.dirty_robots.insert(robot.clone());
            }
        }
        for d in &observations.detections {
            self.features.insert(d.id.clone(), (d.kind.clone(), d.position));
            self.dirty_features.insert(d.id.clone());
        }
        for robot in &observations.failures {
            if !self.lost.contains(robot) {
                self.lost.push(robot.clone());
                self.dirty_robots.insert(robot.clone());
            }
        }
        let changed = !self.dirty_robots.is_empty() || !self.dirty_features.is_empty();
        if t - self.last_full >= 60.0 {
            self.scene(t, true);
        } else if changed && t - self.last_scene >= 1.0 {
            self.scene(t, false);
        }
    }

    /// Ends the file (its summary and footer); the first error on the way, if any.
    pub fn finish(mut self) -> Result<(), String> {
        if let Some(mut writer) = self.writer.take() {
            if let Err(e) = writer.finish() {
                self.error.get_or_insert(mcap_error(&e));
            }
            // The footer may still sit in the buffer: flush it and sync, saying what failed.
            let synced =
                writer.into_inner().into_inner().map_err(|e| e.into_error()).and_then(|f| f.sync_all());
            if let Err(e) = synced {
                self.error.get_or_insert(e.to_string());
            }
        }
        match self.error {
            None => Ok(()),
            Some(e) => Err(e),
        }
    }

    /// The scene: the whole map, or what changed since the last one
    /// (Foxglove keeps entities until replaced).
    fn scene(&mut self, t: f64, whole: bool) {
        self.last_scene = t;
        if whole {
            self.last_full = t;
        }
        let robots = std::mem::take(&mut self.dirty_robots);
        let features = std::mem::take(&mut self.dirty_features);
        let stamp = time(t);
        let mut entities = Vec::new();
        for (robot, pose) in self.poses.iter().filter(|(r, _)| whole || robots.contains(*r)) {
            let kind = self.robot_types.get(robot).map_or("robot", String::as_str);
            let lost = self.lost.contains(robot);
            let colour = if lost { [0.5, 0.5, 0.5, 0.6] } else { palette(kind) };
            let state = if lost { "lost" } else { "alive" };
            entities.push(entity(&stamp, format!("robot/{robot}"), &[("type", kind), ("state", state)], json!({
                "cubes": [{"pose": pose_at(*pose, 0.4), "size": vec3(1.6, 1.6, 0.8), "color": rgba(colour)}],
                "texts": [label(*pose, 1.6, robot)],
            })));
            // The rest of its plan: from where it is through each subtask yet to end.
            let mut points = vec![point(*pose, 0.1)];
            if !lost && let Some(plan) = self.plans.get(robot) {
                points.extend(
                    plan.entries
                        .iter()
                        .filter(|e| e.end > t)
                        .filter_map(|e| e.location)
                        .map(|at| point(at, 0.1)),
                );
            }
            entities.push(entity(&stamp, format!("path/{robot}"), &[], json!({
                "lines": [{
                    "type": 0, "pose": pose_at([0.0, 0.0], 0.0), "thickness": 0.15, "scale_invariant": false,
                    "points": points, "color": rgba({ let [r, g, b, _] = colour; [r, g, b, 0.8] }),
                    "colors": [], "indices": [],
                }],
            })));
        }
        for (id, (kind, at)) in self.features.iter().filter(|(f, _)| whole || features.contains(*f)) {
            entities.push(entity(&stamp, format!("feature/{id}"), &[("kind", kind)], json!({
                "spheres": [{"pose": pose_at(*at, 0.5), "size": vec3(1.2, 1.2, 1.2), "color": rgba([0.9, 0.3, 0.1, 0.9])}],
                "texts": [label(*at, 1.4, &format!("{kind} {id}"))],
            })));
        }
        self.write(SCENE_TOPIC, "foxglove.SceneUpdate", t, &json!({ "deletions": [], "entities": entities }));
    }

    fn write(&mut self, topic: &str, schema: &'static str, t: f64, message: &Value) {
        if self.error.is_some() {
            return;
        }
        if let Err(e) = self.try_write(topic, schema, t, message) {
            self.error = Some(mcap_error(&e));
        }
    }

    fn try_write(
        &mut self,
        topic: &str,
        schema: &'static str,
        t: f64,
        message: &Value,
    ) -> mcap::McapResult<()> {
        let nanos = (t.max(0.0) * 1e9) as u64;
        let data = serde_json::to_vec(message).unwrap_or_default();
        let text = self.schema_texts.entry(schema).or_insert_with(|| schema_text(schema));
        if let Some(writer) = self.writer.as_mut() {
            let schema_id = match self.schemas.get(schema) {
                Some(&id) => id,
                None => {
                    let id = writer.add_schema(schema, "jsonschema", text.as_bytes())?;
                    self.schemas.insert(schema, id);
                    id
                }
            };
            let channel = match self.channels.get(topic) {
                Some(&id) => id,
                None => {
                    let id = writer.add_channel(schema_id, topic, "json", &BTreeMap::new())?;
                    self.channels.insert(topic.to_string(), id);
                    id
                }
            };
            self.sequence += 1;
            let header = mcap::records::MessageHeader {
                channel_id: channel,
                sequence: self.sequence,
                log_time: nanos,
                publish_time: nanos,
            };
            writer.write_to_known_channel(&header, &data)?;
        }
        if let Some(live) = self.live.as_mut() {
            live.send(topic, schema, text, nanos, data);
        }
        Ok(())
    }
}

/// The run's world, its steps also recorded.
pub struct Recorded {
    pub world: Box<dyn World>,
    pub recorder: Shared,
}

impl World for Recorded {
    fn apply(&mut self, commands: &[Command]) -> Result<(), WorldError> {
        self.world.apply(commands)
    }

    fn step(&mut self, dt: f64) -> Result<Observations, WorldError> {
        let observations = self.world.step(dt)?;
        self.recorder.borrow_mut().observed(&observations);
        Ok(observations)
    }

    fn save(&mut self) -> Result<Saved, WorldError> {
        self.world.save()
    }

    fn restore(&mut self, saved: &Saved) -> Result<(), WorldError> {
        self.world.restore(saved)
    }

    fn maintain(&mut self) -> Vec<String> {
        self.world.maintain()
    }

    fn replay(&mut self, dt: f64) -> Result<(), WorldError> {
        // Recorded when it was first taken.
        self.world.replay(dt)
    }
}

/// An MCAP error with the cause underneath it (the OS's, for I/O).
fn mcap_error(error: &mcap::McapError) -> String {
    match error {
        mcap::McapError::Io(e) => e.to_string(),
        other => other.to_string(),
    }
}

/// The run log in a recording, and whether the file was cut short.
pub fn read_log(bytes: &[u8]) -> Result<(Vec<Entry>, bool), String> {
    use mcap::read::Options;
    let stream = mcap::MessageStream::new_with_options(bytes, Options::IgnoreEndMagic.into())
        .map_err(|e| format!("not an MCAP recording: {e}"))?;
    let mut entries = Vec::new();
    let mut cut = false;
    for message in stream {
        let message = match message {
            Ok(m) => m,
            Err(_) if !entries.is_empty() => {
                cut = true;
                break;
            }
            Err(mcap::McapError::UnexpectedEof) => {
                return Err("the recording was cut off before its run log began".into());
            }
            Err(e) => return Err(format!("not an MCAP recording: {e}")),
        };
        if message.channel.topic != LOG_TOPIC {
            continue;
        }
        let entry: Entry = serde_json::from_slice(&message.data)
            .map_err(|e| format!("message {} on {LOG_TOPIC}: not a run log entry: {e}", message.sequence))?;
        entries.push(entry);
    }
    if !matches!(entries.first(), Some(Entry::Start { .. })) {
        return Err(format!("the recording holds no run log (no `start` entry on {LOG_TOPIC})"));
    }
    Ok((entries, cut || !bytes.ends_with(mcap::MAGIC)))
}

/// A scene entity in the map frame, kept until replaced, with the
/// primitives `parts` gives and every other primitive list empty.
fn entity(stamp: &Value, id: String, metadata: &[(&str, &str)], parts: Value) -> Value {
    let metadata: Vec<Value> =
        metadata.iter().map(|(key, value)| json!({ "key": key, "value": value })).collect();
    let mut entity = json!({
        "timestamp": stamp, "frame_id": FRAME, "id": id, "lifetime": time(0.0), "frame_locked": false,
        "metadata": metadata,
    });
    for list in ["arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"] {
        entity[list] = parts.get(list).cloned().unwrap_or_else(|| json!([]));
    }
    entity
}

fn time(t: f64) -> Value {
    let t = t.max(0.0);
    json!({ "sec": t.trunc() as u64, "nsec": ((t.fract() * 1e9) as u32).min(999_999_999) })
}

fn vec3(x: f64, y: f64, z: f64) -> Value {
    json!({ "x": x, "y": y, "z": z })
}

fn point(at: [f64; 2], z: f64) -> Value {
    vec3(at[0], at[1], z)
}

fn pose_at(at: [f64; 2], z: f64) -> Value {
    json!({ "position": point(at, z), "orientation": { "x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0 } })
}

fn rgba([r, g, b, a]: [f64; 4]) -> Value {
    json!({ "r": r, "g": g, "b": b, "a": a })
}

fn label(at: [f64; 2], z: f64, text: &str) -> Value {
    json!({
        "pose": pose_at(at, z), "billboard": true, "font_size": 14.0, "scale_invariant": true,
        "color": rgba([1.0, 1.0, 1.0, 1.0]), "text": text,
    })
}

/// A colour per robot type, the same in every recording.
fn palette(kind: &str) -> [f64; 4] {
    const COLOURS: [[f64; 4]; 6] = [
        [0.20, 0.55, 0.95, 1.0],
        [0.25, 0.80, 0.35, 1.0],
        [0.95, 0.75, 0.15, 1.0],
        [0.70, 0.35, 0.90, 1.0],
        [0.10, 0.80, 0.80, 1.0],
        [0.95, 0.45, 0.60, 1.0],
    ];
    let hash = kind.bytes().fold(0u32, |h, b| h.wrapping_mul(31).wrapping_add(b as u32));
    COLOURS[hash as usize % COLOURS.len()]
}

/// The JSON Schema of each message type. `foxglove.SceneUpdate` describes
/// the fields of Foxglove's scene message that the recordings use.
fn schema_text(name: &str) -> String {
    let object = |description: &str| json!({ "type": "object", "description": description });
    let schema = match name {
        "foxglove.SceneUpdate" => scene_update_schema(),
        "dexter.RunLogEntry" => object("one entry of a dexter-run/1 run log"),
        "dexter.Events" => object("the events of one batch: kind and what"),
        "dexter.RobotPlan" => object("one robot's plan: subtasks with start, end and location"),
        "dexter.TaskDag" => object("the mission's task DAG: nodes, precedence and exclusion edges"),
        "dexter.LayeredDag" => object("every task type's strategies, as subtask DAGs"),
        "dexter.Metrics" => object("the run's metrics"),
        _ => object(name),
    };
    schema.to_string()
}

fn scene_update_schema() -> Value {
    let number = json!({ "type": "number" });
    let vector = json!({ "type": "object", "properties": { "x": number, "y": number, "z": number } });
    let quaternion =
        json!({ "type": "object", "properties": { "x": number, "y": number, "z": number, "w": number } });
    let pose = json!({ "type": "object", "properties": { "position": vector, "orientation": quaternion } });
    let colour =
        json!({ "type": "object", "properties": { "r": number, "g": number, "b": number, "a": number } });
    let time = json!({ "type": "object", "properties": { "sec": { "type": "integer" }, "nsec": { "type": "integer" } } });
    let shape = json!({ "type": "object", "properties": { "pose": pose, "size": vector, "color": colour } });
    let list = |items: Value| json!({ "type": "array", "items": items });
    let line = json!({ "type": "object", "properties": {
        "type": { "type": "integer", "description": "0 line strip, 1 line loop, 2 line list" },
        "pose": pose, "thickness": number, "scale_invariant": { "type": "boolean" },
        "points": list(vector.clone()), "color": colour, "colors": list(colour.clone()),
        "indices": list(json!({ "type": "integer" })),
    }});
    let text = json!({ "type": "object", "properties": {
        "pose": pose, "billboard": { "type": "boolean" }, "font_size": number,
        "scale_invariant": { "type": "boolean" }, "color": colour, "text": { "type": "string" },
    }});
    let pair = json!({ "type": "object", "properties": { "key": { "type": "string" }, "value": { "type": "string" } } });
    let entity = json!({ "type": "object", "properties": {
        "timestamp": time, "frame_id": { "type": "string" }, "id": { "type": "string" }, "lifetime": time,
        "frame_locked": { "type": "boolean" }, "metadata": list(pair),
        "arrows": list(json!({ "type": "object" })), "cubes": list(shape.clone()), "spheres": list(shape.clone()),
        "cylinders": list(json!({ "type": "object" })), "lines": list(line), "triangles": list(json!({ "type": "object" })),
        "texts": list(text), "models": list(json!({ "type": "object" })),
    }});
    let deletion = json!({ "type": "object", "properties": {
        "timestamp": time, "type": { "type": "integer" }, "id": { "type": "string" },
    }});
    json!({
        "title": "foxglove.SceneUpdate", "type": "object",
        "properties": { "deletions": list(deletion), "entities": list(entity) },
    })
}
