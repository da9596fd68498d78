//! The live view: [`super::CHANNELS`] over Foxglove's WebSocket protocol (subprotocol
//! `foxglove.sdk.v1`, or the older name `foxglove.websocket.v1`; JSON messages, the
//! `serverInfo`/`advertise` text messages, `subscribe`/`unsubscribe` from the viewer, binary
//! message-data frames `u8 1, u32 subscription, u64 log time ns, payload`).
//!
//! Outside the RT thread, never in its way: the RT thread hands every N-th tick to this
//! thread through a bounded lock-free ring (full: dropped and counted there); this thread
//! builds the messages and offers each to every viewer's bounded queue (full: dropped and
//! counted); one thread per viewer writes to its socket, so a slow or dead viewer only loses
//! its own messages. A viewer that stops reading for [`WRITE_TIMEOUT`] is disconnected. The
//! latched channels (`/robot_description`, `/part/scene`) bypass the queues: each viewer's
//! thread sends the newest latched message it has not sent, so these are superseded, never
//! dropped.

use std::collections::HashMap;
use std::io::ErrorKind;
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use serde_json::{Value, json};
use tungstenite::handshake::server::{Request, Response};
use tungstenite::http::HeaderValue;
use tungstenite::{Message as WsMessage, WebSocket};

use super::{CHANNELS, Message, PlanScene, Scene, TOPIC_PART_SCENE, TOPIC_ROBOT_DESCRIPTION};
use crate::record::TickRecord;

/// The subprotocols this server speaks, preferred first (the Foxglove SDK's name, and the
/// name of the original ws-protocol, which viewers still offer).
pub const SUBPROTOCOLS: [&str; 2] = ["foxglove.sdk.v1", "foxglove.websocket.v1"];

/// A viewer whose socket takes no bytes for this long is disconnected.
pub const WRITE_TIMEOUT: Duration = Duration::from_secs(2);

/// How often a viewer's thread looks for the viewer's requests.
const READ_POLL: Duration = Duration::from_millis(10);

/// Opcode of a message-data frame.
const OP_MESSAGE_DATA: u8 = 1;

/// Channel ids on the wire: [`CHANNELS`] index + 1.
fn channel_id(index: usize) -> u32 {
    index as u32 + 1
}

/// What the live view did, for the daemon's last words.
#[derive(Debug, Default)]
pub struct LiveCounters {
    /// Viewers that completed the handshake.
    pub viewers: AtomicU64,
    /// Message frames written to viewers.
    pub sent: AtomicU64,
    /// Messages not queued because a viewer's queue was full (a slow viewer).
    pub dropped: AtomicU64,
    /// Connections refused at the handshake (no Foxglove subprotocol, a bad request).
    pub refused: AtomicU64,
}

impl LiveCounters {
    /// One line.
    pub fn summary(&self) -> String {
        format!(
            "{} viewer(s), {} messages sent, {} dropped for slow viewers, {} connections refused",
            self.viewers.load(Ordering::Relaxed),
            self.sent.load(Ordering::Relaxed),
            self.dropped.load(Ordering::Relaxed),
            self.refused.load(Ordering::Relaxed),
        )
    }
}

/// One message on its way to viewers.
struct Outgoing {
    channel: usize,
    log_time_ns: u64,
    data: Arc<Vec<u8>>,
}

/// A connected viewer, as the broadcaster sees it.
struct Viewer {
    /// Bit i: the viewer subscribes to channel i.
    subscribed: Arc<AtomicU32>,
    queue: SyncSender<Outgoing>,
    alive: Arc<AtomicBool>,
}

/// The latest message of each latched channel (`/robot_description`, `/part/scene`), sent to a
/// viewer when it subscribes.
type Latched = Arc<Mutex<HashMap<usize, (u64, Arc<Vec<u8>>)>>>;

/// The live view's thread.
pub struct LiveThread<'a> {
    /// Bound by [`bind`].
    pub listener: TcpListener,
    /// Every N-th tick from the RT thread.
    pub ticks: rtrb::Consumer<TickRecord>,
    /// Plans as they are made.
    pub plans: Receiver<Arc<PlanScene>>,
    /// The scene builder.
    pub scene: Scene,
    /// The simulator's truth, if one runs.
    pub truth: super::TruthSource<'a>,
    /// Messages each viewer may have queued.
    pub viewer_queue: usize,
    /// Counters, shared with the daemon.
    pub counters: Arc<LiveCounters>,
}

/// Binds the live view's address (port 0: any free port; [`TcpListener::local_addr`] says
/// which).
pub fn bind(addr: SocketAddr) -> std::io::Result<TcpListener> {
    let listener = TcpListener::bind(addr)?;
    listener.set_nonblocking(true)?;
    Ok(listener)
}

impl LiveThread<'_> {
    /// Serves until `stop`.
    pub fn run(mut self, stop: &AtomicBool) {
        let latched: Latched = Arc::new(Mutex::new(HashMap::new()));
        let rd = self.scene.robot_description();
        latch(&latched, rd.channel, 0, Arc::new(rd.data));
        let mut viewers: Vec<Viewer> = Vec::new();
        std::thread::scope(|scope| {
            while !stop.load(Ordering::Acquire) {
                // New viewers.
                loop {
                    match self.listener.accept() {
                        Ok((stream, peer)) => {
                            let (tx, rx) = mpsc::sync_channel(self.viewer_queue.max(1));
                            let viewer = Viewer {
                                subscribed: Arc::new(AtomicU32::new(0)),
                                queue: tx,
                                alive: Arc::new(AtomicBool::new(true)),
                            };
                            let session = ViewerSession {
                                subscribed: viewer.subscribed.clone(),
                                alive: viewer.alive.clone(),
                                latched: latched.clone(),
                                counters: self.counters.clone(),
                            };
                            viewers.push(viewer);
                            let spawned = std::thread::Builder::new()
                                .name("ffd-foxglove-viewer".into())
                                .spawn_scoped(scope, move || session.serve(stream, rx, stop));
                            if let Err(e) = spawned {
                                eprintln!("ffd: foxglove: cannot serve {peer}: {e}");
                            }
                        }
                        Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                        Err(e) => {
                            eprintln!("ffd: foxglove: accept: {e}");
                            break;
                        }
                    }
                }
                viewers.retain(|v| v.alive.load(Ordering::Acquire));
                // Plans, the truth, ticks.
                while let Ok(p) = self.plans.try_recv() {
                    self.scene.add_plan(p);
                }
                if let Some(t) = self.truth.poll() {
                    self.scene.set_truth(t);
                }
                let mut n = 0;
                while let Ok(t) = self.ticks.pop() {
                    n += 1;
                    for m in self.scene.tick(t.wall_ns, &t.state) {
                        self.offer(&viewers, &latched, t.wall_ns, m);
                    }
                }
                if n == 0 {
                    std::thread::sleep(Duration::from_millis(5));
                }
            }
            // The viewers' threads end at `stop`.
        });
    }

    fn offer(&self, viewers: &[Viewer], latched: &Latched, ns: u64, m: Message) {
        let data = Arc::new(m.data);
        let topic = CHANNELS[m.channel].topic;
        if topic == TOPIC_PART_SCENE || topic == TOPIC_ROBOT_DESCRIPTION {
            // Each viewer's thread sends the newest latched message itself: never dropped,
            // only superseded.
            latch(latched, m.channel, ns, data);
            return;
        }
        for v in viewers {
            if v.subscribed.load(Ordering::Acquire) & (1 << m.channel) == 0 {
                continue;
            }
            let out = Outgoing {
                channel: m.channel,
                log_time_ns: ns,
                data: data.clone(),
            };
            match v.queue.try_send(out) {
                Ok(()) => {}
                Err(TrySendError::Full(_)) => {
                    self.counters.dropped.fetch_add(1, Ordering::Relaxed);
                }
                Err(TrySendError::Disconnected(_)) => {}
            }
        }
    }
}

fn latch(latched: &Latched, channel: usize, ns: u64, data: Arc<Vec<u8>>) {
    if let Ok(mut l) = latched.lock() {
        l.insert(channel, (ns, data));
    }
}

/// One viewer's connection, on its own thread.
struct ViewerSession {
    subscribed: Arc<AtomicU32>,
    alive: Arc<AtomicBool>,
    latched: Latched,
    counters: Arc<LiveCounters>,
}

/// The subprotocol to answer with: the first of ours the viewer offers.
fn choose_subprotocol(req: &Request) -> Option<&'static str> {
    let offered: Vec<String> = req
        .headers()
        .get_all("sec-websocket-protocol")
        .iter()
        .filter_map(|h| h.to_str().ok())
        .flat_map(|h| h.split(',').map(|s| s.trim().to_string()))
        .collect();
    SUBPROTOCOLS
        .into_iter()
        .find(|p| offered.iter().any(|o| o == p))
}

/// `serverInfo`.
fn server_info() -> Value {
    json!({"op": "serverInfo", "name": "ffd", "capabilities": [], "supportedEncodings": [],
           "metadata": {"version": env!("CARGO_PKG_VERSION")}})
}

/// `advertise` of every channel.
fn advertise() -> Value {
    let channels: Vec<Value> = CHANNELS
        .iter()
        .enumerate()
        .map(|(i, c)| {
            json!({"id": channel_id(i), "topic": c.topic, "encoding": "json",
                   "schemaName": c.schema_name, "schemaEncoding": "jsonschema", "schema": c.schema})
        })
        .collect();
    json!({"op": "advertise", "channels": channels})
}

/// A message-data frame.
fn message_data(subscription: u32, log_time_ns: u64, payload: &[u8]) -> Vec<u8> {
    let mut f = Vec::with_capacity(13 + payload.len());
    f.push(OP_MESSAGE_DATA);
    f.extend_from_slice(&subscription.to_le_bytes());
    f.extend_from_slice(&log_time_ns.to_le_bytes());
    f.extend_from_slice(payload);
    f
}

/// Why a viewer's connection ended.
type Ended = Result<(), String>;

impl ViewerSession {
    fn serve(self, stream: TcpStream, queue: Receiver<Outgoing>, stop: &AtomicBool) {
        let peer = stream
            .peer_addr()
            .map_or_else(|_| "a viewer".into(), |a| a.to_string());
        if let Err(e) = self.session(stream, &queue, stop) {
            eprintln!("ffd: foxglove: {peer}: {e}");
        }
        self.alive.store(false, Ordering::Release);
    }

    fn session(&self, stream: TcpStream, queue: &Receiver<Outgoing>, stop: &AtomicBool) -> Ended {
        let err = |e: std::io::Error| e.to_string();
        stream.set_nonblocking(false).map_err(err)?;
        stream
            .set_read_timeout(Some(Duration::from_secs(5)))
            .map_err(err)?;
        stream.set_write_timeout(Some(WRITE_TIMEOUT)).map_err(err)?;
        stream.set_nodelay(true).map_err(err)?;
        let callback = |req: &Request, mut res: Response| match choose_subprotocol(req) {
            Some(p) => {
                res.headers_mut()
                    .insert("sec-websocket-protocol", HeaderValue::from_static(p));
                Ok(res)
            }
            None => {
                let mut refusal = tungstenite::handshake::server::ErrorResponse::new(Some(
                    format!("offer one of the subprotocols {SUBPROTOCOLS:?}"),
                ));
                *refusal.status_mut() = tungstenite::http::StatusCode::BAD_REQUEST;
                Err(refusal)
            }
        };
        let mut ws = match tungstenite::accept_hdr(stream, callback) {
            Ok(ws) => ws,
            Err(e) => {
                self.counters.refused.fetch_add(1, Ordering::Relaxed);
                return Err(format!("handshake: {e}"));
            }
        };
        self.counters.viewers.fetch_add(1, Ordering::Relaxed);
        ws.get_ref()
            .set_read_timeout(Some(READ_POLL))
            .map_err(err)?;
        let send = |ws: &mut WebSocket<TcpStream>, m: WsMessage| {
            ws.send(m).map_err(|e| format!("send: {e}"))
        };
        send(&mut ws, WsMessage::text(server_info().to_string()))?;
        send(&mut ws, WsMessage::text(advertise().to_string()))?;
        // Subscription id by channel index.
        let mut subscriptions: HashMap<usize, u32> = HashMap::new();
        // The latched message last sent on each channel.
        let mut latched_sent: HashMap<usize, Arc<Vec<u8>>> = HashMap::new();
        while !stop.load(Ordering::Acquire) {
            match ws.read() {
                Ok(WsMessage::Text(t)) => {
                    // A new subscription gets the channel's newest latched message anew.
                    for channel in self.request(&t, &mut subscriptions)? {
                        latched_sent.remove(&channel);
                    }
                }
                Ok(WsMessage::Close(_)) => return Ok(()),
                Ok(_) => {}
                Err(tungstenite::Error::Io(e))
                    if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
                Err(tungstenite::Error::ConnectionClosed | tungstenite::Error::AlreadyClosed) => {
                    return Ok(());
                }
                Err(e) => return Err(format!("read: {e}")),
            }
            while let Ok(m) = queue.try_recv() {
                if let Some(&id) = subscriptions.get(&m.channel) {
                    send(
                        &mut ws,
                        WsMessage::binary(message_data(id, m.log_time_ns, &m.data)),
                    )?;
                    self.counters.sent.fetch_add(1, Ordering::Relaxed);
                }
            }
            for (channel, id, ns, data) in self.unsent_latched(&subscriptions, &latched_sent) {
                send(&mut ws, WsMessage::binary(message_data(id, ns, &data)))?;
                self.counters.sent.fetch_add(1, Ordering::Relaxed);
                latched_sent.insert(channel, data);
            }
        }
        let _ = ws.close(None);
        let _ = ws.flush();
        Ok(())
    }

    /// The latched messages of subscribed channels that differ from the one last sent there:
    /// (channel, subscription id, log time ns, payload).
    fn unsent_latched(
        &self,
        subscriptions: &HashMap<usize, u32>,
        sent: &HashMap<usize, Arc<Vec<u8>>>,
    ) -> Vec<(usize, u32, u64, Arc<Vec<u8>>)> {
        let Ok(latched) = self.latched.lock() else {
            return Vec::new();
        };
        latched
            .iter()
            .filter_map(|(&channel, (ns, data))| {
                let &id = subscriptions.get(&channel)?;
                let fresh = sent.get(&channel).is_none_or(|s| !Arc::ptr_eq(s, data));
                fresh.then(|| (channel, id, *ns, data.clone()))
            })
            .collect()
    }

    /// A viewer's text request: `subscribe` (returns the channels subscribed), `unsubscribe`;
    /// anything else is ignored, as the protocol asks. A request that is not JSON ends the
    /// connection.
    fn request(&self, text: &str, subs: &mut HashMap<usize, u32>) -> Result<Vec<usize>, String> {
        let v: Value =
            serde_json::from_str(text).map_err(|e| format!("request is not JSON: {e}"))?;
        let mut added = Vec::new();
        match v["op"].as_str() {
            Some("subscribe") => {
                for s in v["subscriptions"].as_array().into_iter().flatten() {
                    let (Some(id), Some(ch)) = (s["id"].as_u64(), s["channelId"].as_u64()) else {
                        continue;
                    };
                    let Some(index) = (ch as usize).checked_sub(1).filter(|i| *i < CHANNELS.len())
                    else {
                        continue;
                    };
                    subs.insert(index, id as u32);
                    added.push(index);
                }
            }
            Some("unsubscribe") => {
                for id in v["subscriptionIds"].as_array().into_iter().flatten() {
                    subs.retain(|_, s| Some(u64::from(*s)) != id.as_u64());
                }
            }
            _ => {}
        }
        let mask = subs.keys().fold(0u32, |m, i| m | (1 << i));
        self.subscribed.store(mask, Ordering::Release);
        Ok(added)
    }
}
