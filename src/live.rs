//! `dexterc run --live`: the recording's channels served live over
//! Foxglove's WebSocket protocol (`foxglove.websocket.v1`), so Foxglove
//! shows the run as it happens. Loopback by default.
//!
//! One thread accepts; each client has a thread of its own that answers its
//! `subscribe`/`unsubscribe` requests and writes what the run sends it. The
//! run never waits for a client: messages go through an unbounded channel
//! per client, and a client that falls far behind is dropped. A new client
//! is told every channel so far and gets each channel's latest message on
//! subscribing.

use std::collections::BTreeMap;
use std::io::ErrorKind;
use std::net::{TcpListener, TcpStream};
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use serde_json::{Value, json};
use tungstenite::{Message, WebSocket};

/// The subprotocol Foxglove speaks.
pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";
/// Messages queued for one client before it counts as gone.
const BACKLOG: usize = 10_000;

#[derive(Clone)]
struct Channel {
    id: u32,
    topic: String,
    schema_name: String,
    schema: String,
}

enum Out {
    Advertise(Channel),
    Message { channel: u32, time_ns: u64, data: Arc<Vec<u8>> },
}

#[derive(Default)]
struct Shared {
    channels: Vec<Channel>,
    latest: BTreeMap<u32, (u64, Arc<Vec<u8>>)>,
    clients: Vec<(Sender<Out>, Arc<std::sync::atomic::AtomicUsize>)>,
}

/// A running server.
pub struct Server {
    shared: Arc<Mutex<Shared>>,
    topics: BTreeMap<String, u32>,
    pub address: std::net::SocketAddr,
}

impl Server {
    /// Listens on `address` (`HOST:PORT`).
    pub fn start(address: &str) -> Result<Server, String> {
        let listener =
            TcpListener::bind(address).map_err(|e| format!("--live: cannot listen on {address}: {e}"))?;
        let bound = listener.local_addr().map_err(|e| format!("--live: {e}"))?;
        let shared = Arc::new(Mutex::new(Shared::default()));
        let accepting = shared.clone();
        std::thread::spawn(move || {
            for stream in listener.incoming().flatten() {
                let shared = accepting.clone();
                std::thread::spawn(move || serve(stream, &shared));
            }
        });
        Ok(Server { shared, topics: BTreeMap::new(), address: bound })
    }

    /// Sends a message on a topic, advertising the topic the first time.
    pub fn send(&mut self, topic: &str, schema_name: &str, schema: &str, time_ns: u64, data: Vec<u8>) {
        let mut shared = self.shared.lock().unwrap_or_else(|p| p.into_inner());
        let id = match self.topics.get(topic) {
            Some(&id) => id,
            None => {
                let id = self.topics.len() as u32 + 1;
                self.topics.insert(topic.to_string(), id);
                let channel = Channel {
                    id,
                    topic: topic.into(),
                    schema_name: schema_name.into(),
                    schema: schema.into(),
                };
                shared.channels.push(channel.clone());
                shared.clients.retain(|(client, _)| client.send(Out::Advertise(channel.clone())).is_ok());
                id
            }
        };
        let data = Arc::new(data);
        shared.latest.insert(id, (time_ns, data.clone()));
        shared.clients.retain(|(client, queued)| {
            // A client this far behind is not reading: let it go.
            queued.load(std::sync::atomic::Ordering::Relaxed) < BACKLOG
                && client.send(Out::Message { channel: id, time_ns, data: data.clone() }).is_ok()
                && {
                    queued.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    true
                }
        });
    }
}

/// One client, from the handshake to its leaving.
fn serve(stream: TcpStream, shared: &Arc<Mutex<Shared>>) {
    let _ = stream.set_nodelay(true);
    let choose = |request: &tungstenite::handshake::server::Request,
                  mut response: tungstenite::handshake::server::Response| {
        let offered = request
            .headers()
            .get_all("sec-websocket-protocol")
            .iter()
            .filter_map(|v| v.to_str().ok())
            .flat_map(|v| v.split(',').map(str::trim))
            .any(|p| p == SUBPROTOCOL);
        if offered {
            response
                .headers_mut()
                .insert("sec-websocket-protocol", tungstenite::http::HeaderValue::from_static(SUBPROTOCOL));
            Ok(response)
        } else {
            let mut refusal = tungstenite::handshake::server::ErrorResponse::new(Some(format!(
                "this server speaks the `{SUBPROTOCOL}` subprotocol only"
            )));
            *refusal.status_mut() = tungstenite::http::StatusCode::BAD_REQUEST;
            Err(refusal)
        }
    };
    let Ok(mut socket) = tungstenite::accept_hdr(stream, choose) else { return };
    let (sender, receiver) = mpsc::channel();
    let queued = Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let (channels, latest) = {
        let mut shared = shared.lock().unwrap_or_else(|p| p.into_inner());
        shared.clients.push((sender, queued.clone()));
        (shared.channels.clone(), shared.latest.clone())
    };
    let info = json!({
        "op": "serverInfo", "name": concat!("dexterc ", env!("CARGO_PKG_VERSION")),
        "capabilities": [], "supportedEncodings": [], "metadata": {}, "sessionId": format!("{}", std::process::id()),
    });
    if send_text(&mut socket, &info).is_err() || advertise(&mut socket, &channels).is_err() {
        return;
    }
    let _ = socket.get_ref().set_read_timeout(Some(Duration::from_millis(20)));
    let _ = talk(&mut socket, &receiver, &queued, &latest);
    let _ = socket.close(None);
}

/// Reads requests and writes messages until the client or the run goes.
fn talk(
    socket: &mut WebSocket<TcpStream>,
    receiver: &Receiver<Out>,
    queued: &std::sync::atomic::AtomicUsize,
    latest: &BTreeMap<u32, (u64, Arc<Vec<u8>>)>,
) -> Result<(), tungstenite::Error> {
    // Channel id to the client's subscription id.
    let mut subscribed: BTreeMap<u32, u32> = BTreeMap::new();
    loop {
        match socket.read() {
            Ok(Message::Text(text)) => {
                let Ok(request) = serde_json::from_str::<Value>(text.as_str()) else { continue };
                match request["op"].as_str() {
                    Some("subscribe") => {
                        for s in request["subscriptions"].as_array().into_iter().flatten() {
                            let (Some(id), Some(channel)) = (s["id"].as_u64(), s["channelId"].as_u64())
                            else {
                                continue;
                            };
                            subscribed.insert(channel as u32, id as u32);
                            if let Some((time_ns, data)) = latest.get(&(channel as u32)) {
                                socket.send(frame(id as u32, *time_ns, data))?;
                            }
                        }
                    }
                    Some("unsubscribe") => {
                        for id in request["subscriptionIds"].as_array().into_iter().flatten() {
                            subscribed.retain(|_, s| Some(*s as u64) != id.as_u64());
                        }
                    }
                    _ => {}
                }
            }
            Ok(Message::Close(_)) => return Ok(()),
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
            Err(e) => return Err(e),
        }
        loop {
            match receiver.try_recv() {
                Ok(Out::Advertise(channel)) => advertise(socket, &[channel])?,
                Ok(Out::Message { channel, time_ns, data }) => {
                    queued.fetch_sub(1, std::sync::atomic::Ordering::Relaxed);
                    if let Some(&id) = subscribed.get(&channel) {
                        socket.write(frame(id, time_ns, &data))?;
                    }
                }
                Err(mpsc::TryRecvError::Empty) => break,
                Err(mpsc::TryRecvError::Disconnected) => return Ok(()),
            }
        }
        socket.flush()?;
    }
}

fn send_text(socket: &mut WebSocket<TcpStream>, value: &Value) -> Result<(), tungstenite::Error> {
    socket.send(Message::text(value.to_string()))
}

fn advertise(socket: &mut WebSocket<TcpStream>, channels: &[Channel]) -> Result<(), tungstenite::Error> {
    if channels.is_empty() {
        return Ok(());
    }
    let channels: Vec<Value> = channels
        .iter()
        .map(|c| {
            json!({
                "id": c.id, "topic": c.topic, "encoding": "json", "schemaName": c.schema_name,
                "schema": c.schema, "schemaEncoding": "jsonschema",
            })
        })
        .collect();
    send_text(socket, &json!({ "op": "advertise", "channels": channels }))
}

/// A message frame: opcode 1, the subscription id, the time, the payload.
fn frame(subscription: u32, time_ns: u64, data: &[u8]) -> Message {
    let mut bytes = Vec::with_capacity(13 + data.len());
    bytes.push(1);
    bytes.extend_from_slice(&subscription.to_le_bytes());
    bytes.extend_from_slice(&time_ns.to_le_bytes());
    bytes.extend_from_slice(data);
    Message::binary(bytes)
}
