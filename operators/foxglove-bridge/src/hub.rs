//! The server side of Foxglove's WebSocket protocol (`foxglove.websocket.v1`): channels,
//! clients, their subscriptions, and who may connect. No dora here.
//!
//! The node publishes; each client has a bounded queue that a slow client overflows (its
//! oldest frames are dropped and counted), so a viewer never slows the dataflow. A client that
//! subscribes gets the channel's last message at once (a calibration sent once at the start is
//! not missed by a viewer that connects later).

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::io::ErrorKind;
use std::net::{TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;

use base64::Engine;
use feelforce_foxglove::Encoded;
use serde_json::{Value, json};
use tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tungstenite::http::{HeaderValue, StatusCode};
use tungstenite::protocol::WebSocketConfig;
use tungstenite::{Message as WsMessage, WebSocket};

/// The subprotocol this server speaks.
pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";
/// Largest message a client may send (its subscribe requests are small).
pub const MAX_CLIENT_MESSAGE: usize = 64 << 10;

/// Who may connect.
#[derive(Debug, Clone)]
pub struct Policy {
    /// `host:port` names a request may carry in `Host`.
    pub hosts: Vec<String>,
    /// Origins a browser may connect from (a request without `Origin` is not from a web page:
    /// the desktop app, a script).
    pub origins: Vec<String>,
}

impl Policy {
    /// Checks the handshake's `Host`, `Origin` and subprotocol; `Err` is the status and the
    /// sentence for the refusal.
    pub fn check(&self, req: &Request) -> Result<(), (StatusCode, String)> {
        let header = |name: &str| req.headers().get(name).and_then(|v| v.to_str().ok());
        match header("host") {
            Some(h) if self.hosts.iter().any(|x| h.eq_ignore_ascii_case(x)) => {}
            other => {
                return Err((
                    StatusCode::FORBIDDEN,
                    format!(
                        "wrong Host {:?}: connect to ws://{} (a page that reached this port under another name is refused)",
                        other.unwrap_or(""),
                        self.hosts.first().map_or("", String::as_str)
                    ),
                ));
            }
        }
        if let Some(o) = header("origin")
            && !self
                .origins
                .iter()
                .any(|a| a == "*" || o.eq_ignore_ascii_case(a))
        {
            return Err((
                StatusCode::FORBIDDEN,
                format!(
                    "connections from the web page {o:?} are refused: add its origin to FF_FOXGLOVE_ORIGINS to allow it"
                ),
            ));
        }
        let offered = req
            .headers()
            .get_all("sec-websocket-protocol")
            .iter()
            .filter_map(|v| v.to_str().ok())
            .flat_map(|v| v.split(','))
            .any(|p| p.trim() == SUBPROTOCOL);
        if !offered {
            return Err((
                StatusCode::BAD_REQUEST,
                format!("this server speaks the {SUBPROTOCOL} subprotocol only"),
            ));
        }
        Ok(())
    }
}

/// A channel as advertised.
#[derive(Debug, Clone)]
struct Channel {
    id: u32,
    advert: Value,
    last: Option<(u64, Arc<Vec<u8>>)>,
}

/// What a client's writer sends.
enum Out {
    Text(String),
    Binary(Vec<u8>),
}

#[derive(Default)]
struct Queue {
    items: VecDeque<Out>,
    closed: bool,
}

struct Client {
    /// channel id -> subscription id
    subs: Mutex<HashMap<u32, u32>>,
    queue: Mutex<Queue>,
    ready: Condvar,
    capacity: usize,
    dropped: AtomicU64,
}

impl Client {
    fn push(&self, out: Out) {
        let mut q = self.queue.lock().unwrap_or_else(|e| e.into_inner());
        if q.closed {
            return;
        }
        if q.items.len() >= self.capacity {
            // the oldest binary frame goes (advertisements and statuses stay)
            if let Some(i) = q.items.iter().position(|o| matches!(o, Out::Binary(_))) {
                q.items.remove(i);
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
        q.items.push_back(out);
        self.ready.notify_one();
    }

    fn close(&self) {
        let mut q = self.queue.lock().unwrap_or_else(|e| e.into_inner());
        q.closed = true;
        self.ready.notify_all();
    }
}

#[derive(Default)]
struct State {
    channels: BTreeMap<(String, String), Channel>,
    clients: Vec<Arc<Client>>,
    next_id: u32,
}

/// The server's shared state: the node publishes into it, client threads serve from it.
pub struct Hub {
    state: Mutex<State>,
    name: String,
    session: String,
    max_clients: usize,
    queue: usize,
    stop: AtomicBool,
    connected: AtomicU64,
}

fn frame(sub: u32, log_ns: u64, data: &[u8]) -> Vec<u8> {
    let mut b = Vec::with_capacity(13 + data.len());
    b.push(0x01);
    b.extend_from_slice(&sub.to_le_bytes());
    b.extend_from_slice(&log_ns.to_le_bytes());
    b.extend_from_slice(data);
    b
}

fn status(level: u8, message: &str) -> String {
    json!({"op": "status", "level": level, "message": message}).to_string()
}

impl Hub {
    /// A hub for at most `max_clients` viewers with `queue` frames each.
    pub fn new(name: &str, max_clients: usize, queue: usize) -> Arc<Hub> {
        let session = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_millis())
            .to_string();
        Arc::new(Hub {
            state: Mutex::new(State::default()),
            name: name.to_owned(),
            session,
            max_clients,
            queue: queue.max(1),
            stop: AtomicBool::new(false),
            connected: AtomicU64::new(0),
        })
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Viewers connected now.
    pub fn clients(&self) -> usize {
        self.lock().clients.len()
    }

    /// Viewers connected since the start.
    pub fn connected_total(&self) -> u64 {
        self.connected.load(Ordering::Relaxed)
    }

    /// Frames dropped for slow viewers, all clients together.
    pub fn dropped(&self) -> u64 {
        self.lock()
            .clients
            .iter()
            .map(|c| c.dropped.load(Ordering::Relaxed))
            .sum()
    }

    /// Publishes one message: advertises its channel when new, sends it to every subscriber,
    /// keeps it as the channel's last.
    pub fn publish(&self, m: Encoded, log_ns: u64) {
        let mut st = self.lock();
        let key = (m.topic.clone(), m.schema.name.clone());
        if !st.channels.contains_key(&key) {
            st.next_id += 1;
            let id = st.next_id;
            let schema = match m.schema.encoding.as_str() {
                "protobuf" => base64::engine::general_purpose::STANDARD.encode(&m.schema.data),
                _ => String::from_utf8_lossy(&m.schema.data).into_owned(),
            };
            let advert = json!({
                "id": id,
                "topic": m.topic,
                "encoding": m.message_encoding,
                "schemaName": m.schema.name,
                "schema": schema,
                "schemaEncoding": m.schema.encoding,
            });
            let text = json!({"op": "advertise", "channels": [advert.clone()]}).to_string();
            for c in &st.clients {
                c.push(Out::Text(text.clone()));
            }
            st.channels.insert(
                key.clone(),
                Channel {
                    id,
                    advert,
                    last: None,
                },
            );
        }
        // the message's bytes move in: kept once as the channel's last, framed per subscriber
        let data = Arc::new(m.data);
        let ch = st.channels.get_mut(&key).expect("inserted above");
        ch.last = Some((log_ns, data.clone()));
        let id = ch.id;
        for c in &st.clients {
            let sub = c
                .subs
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .get(&id)
                .copied();
            if let Some(sub) = sub {
                c.push(Out::Binary(frame(sub, log_ns, &data)));
            }
        }
    }

    /// Handles one text message of a client (subscribe, unsubscribe); what it cannot follow
    /// is answered with a status message, never an error of the server.
    fn on_client_text(&self, client: &Client, text: &str) {
        let v: Value = match serde_json::from_str(text) {
            Ok(v) => v,
            Err(e) => return client.push(Out::Text(status(2, &format!("not JSON: {e}")))),
        };
        match v["op"].as_str() {
            Some("subscribe") => {
                let Some(list) = v["subscriptions"].as_array() else {
                    return client
                        .push(Out::Text(status(2, "subscribe: no `subscriptions` array")));
                };
                let st = self.lock();
                let mut subs = client.subs.lock().unwrap_or_else(|e| e.into_inner());
                for s in list {
                    let (Some(sub), Some(ch)) = (
                        s["id"].as_u64().and_then(|x| u32::try_from(x).ok()),
                        s["channelId"].as_u64().and_then(|x| u32::try_from(x).ok()),
                    ) else {
                        client.push(Out::Text(status(2, &format!("subscribe: bad entry {s}"))));
                        continue;
                    };
                    let Some(channel) = st.channels.values().find(|c| c.id == ch) else {
                        client.push(Out::Text(status(1, &format!("subscribe: no channel {ch}"))));
                        continue;
                    };
                    if subs.values().any(|x| *x == sub) {
                        client.push(Out::Text(status(
                            2,
                            &format!("subscribe: id {sub} is in use"),
                        )));
                        continue;
                    }
                    subs.insert(ch, sub);
                    if let Some((t, data)) = &channel.last {
                        client.push(Out::Binary(frame(sub, *t, data)));
                    }
                }
            }
            Some("unsubscribe") => {
                let ids: Vec<u64> = v["subscriptionIds"]
                    .as_array()
                    .map(|a| a.iter().filter_map(Value::as_u64).collect())
                    .unwrap_or_default();
                let mut subs = client.subs.lock().unwrap_or_else(|e| e.into_inner());
                subs.retain(|_, s| !ids.contains(&(*s as u64)));
            }
            Some(op) => client.push(Out::Text(status(
                1,
                &format!("`{op}` is not supported by this server"),
            ))),
            None => client.push(Out::Text(status(2, "a message without `op`"))),
        }
    }

    /// Stops serving: every client is closed.
    pub fn shutdown(&self) {
        self.stop.store(true, Ordering::Relaxed);
        for c in self.lock().clients.drain(..) {
            c.close();
        }
    }

    /// Serves `listener` until [`Hub::shutdown`]: one thread per viewer.
    pub fn serve(self: &Arc<Self>, listener: TcpListener, policy: Policy) {
        let hub = self.clone();
        std::thread::spawn(move || {
            for stream in listener.incoming() {
                if hub.stop.load(Ordering::Relaxed) {
                    return;
                }
                let Ok(stream) = stream else { continue };
                let (hub, policy) = (hub.clone(), policy.clone());
                std::thread::spawn(move || {
                    let peer = stream
                        .peer_addr()
                        .map(|a| a.to_string())
                        .unwrap_or_default();
                    if let Err(e) = hub.client(stream, &policy) {
                        tracing::info!(%peer, "viewer: {e}");
                    }
                });
            }
        });
    }

    fn client(self: &Arc<Self>, stream: TcpStream, policy: &Policy) -> Result<(), String> {
        // a handshake gets 5 s; a peer that sends nothing is not kept
        stream
            .set_read_timeout(Some(Duration::from_secs(5)))
            .map_err(|e| e.to_string())?;
        let full = self.clients() >= self.max_clients;
        let callback = |req: &Request, mut res: Response| -> Result<Response, ErrorResponse> {
            let refuse = |code: StatusCode, why: String| {
                let mut r = ErrorResponse::new(Some(why));
                *r.status_mut() = code;
                r
            };
            if let Err((code, why)) = policy.check(req) {
                return Err(refuse(code, why));
            }
            if full {
                return Err(refuse(
                    StatusCode::SERVICE_UNAVAILABLE,
                    format!(
                        "{} viewers are connected already (FF_FOXGLOVE_MAX_CLIENTS)",
                        self.max_clients
                    ),
                ));
            }
            res.headers_mut().insert(
                "sec-websocket-protocol",
                HeaderValue::from_static(SUBPROTOCOL),
            );
            Ok(res)
        };
        let config = WebSocketConfig::default()
            .max_message_size(Some(MAX_CLIENT_MESSAGE))
            .max_frame_size(Some(MAX_CLIENT_MESSAGE));
        let mut ws = tungstenite::accept_hdr_with_config(stream, callback, Some(config))
            .map_err(|e| format!("handshake refused or failed: {e}"))?;
        ws.get_ref()
            .set_read_timeout(Some(Duration::from_millis(20)))
            .map_err(|e| e.to_string())?;
        let client = Arc::new(Client {
            subs: Mutex::new(HashMap::new()),
            queue: Mutex::new(Queue::default()),
            ready: Condvar::new(),
            capacity: self.queue,
            dropped: AtomicU64::new(0),
        });
        {
            let mut st = self.lock();
            client.push(Out::Text(
                json!({
                    "op": "serverInfo",
                    "name": self.name,
                    "capabilities": [],
                    "supportedEncodings": [],
                    "metadata": {"server": "feelforce ff-foxglove"},
                    "sessionId": self.session,
                })
                .to_string(),
            ));
            let adverts: Vec<Value> = st.channels.values().map(|c| c.advert.clone()).collect();
            client.push(Out::Text(
                json!({"op": "advertise", "channels": adverts}).to_string(),
            ));
            st.clients.push(client.clone());
        }
        self.connected.fetch_add(1, Ordering::Relaxed);
        let r = self.pump(&mut ws, &client);
        client.close();
        self.lock().clients.retain(|c| !Arc::ptr_eq(c, &client));
        let _ = ws.close(None);
        let _ = ws.flush();
        r
    }

    /// Sends what is queued and reads what the viewer asks, until it leaves or the server
    /// stops.
    fn pump(&self, ws: &mut WebSocket<TcpStream>, client: &Client) -> Result<(), String> {
        loop {
            let batch: Vec<Out> = {
                let mut q = client.queue.lock().unwrap_or_else(|e| e.into_inner());
                if q.items.is_empty() && !q.closed {
                    q = client
                        .ready
                        .wait_timeout(q, Duration::from_millis(20))
                        .unwrap_or_else(|e| e.into_inner())
                        .0;
                }
                if q.closed {
                    return Ok(());
                }
                q.items.drain(..).collect()
            };
            for out in batch {
                let m = match out {
                    Out::Text(t) => WsMessage::text(t),
                    Out::Binary(b) => WsMessage::binary(b),
                };
                ws.send(m).map_err(|e| format!("sending: {e}"))?;
            }
            match ws.read() {
                Ok(WsMessage::Text(t)) => self.on_client_text(client, t.as_str()),
                Ok(WsMessage::Binary(_)) => client.push(Out::Text(status(
                    1,
                    "client publishing is not supported by this server",
                ))),
                Ok(WsMessage::Close(_)) => return Ok(()),
                Ok(_) => {}
                Err(tungstenite::Error::Io(e))
                    if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
                Err(tungstenite::Error::ConnectionClosed) => return Ok(()),
                Err(e) => return Err(format!("reading: {e}")),
            }
        }
    }
}
