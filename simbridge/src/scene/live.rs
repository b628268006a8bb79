//! The live view: the scene served to Foxglove or Lichtblick over the
//! Foxglove WebSocket protocol (`foxglove.websocket.v1`).
//!
//! The protocol, as these viewers speak it: the client opens a WebSocket
//! offering the subprotocol `foxglove.websocket.v1`; the server sends
//! `serverInfo` and `advertise` (every channel: id, topic, encoding, schema
//! name, the schema base64-encoded); the client sends `subscribe`
//! (`{id, channelId}` pairs) and `unsubscribe`; the server sends each
//! message of a subscribed channel as a binary frame: opcode `0x01`, the
//! subscription id (u32 LE), the log time (u64 LE, ns), the payload.
//!
//! The Foxglove SDK's own server negotiates only `foxglove.sdk.v1`, which
//! older viewers and third-party clients do not offer; this one speaks the
//! published v1 protocol, which current Foxglove and Lichtblick still offer.
//!
//! **The fleet never waits for a viewer.** [`LiveSink::message`] only
//! queues a frame for each subscribed client (a bounded queue per client,
//! [`CLIENT_QUEUE`] frames); a client that falls behind loses frames,
//! counted in [`LiveView::dropped`], and its socket is written by a task of
//! its own.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use base64::Engine as _;
use futures_util::{SinkExt, StreamExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::mpsc;
use tokio_tungstenite::tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tokio_tungstenite::tungstenite::http::{HeaderValue, StatusCode};
use tokio_tungstenite::tungstenite::Message as WsMessage;

use super::{ChannelSpec, SceneSink};

/// The subprotocol.
pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";
/// Frames queued per client before it loses some.
pub const CLIENT_QUEUE: usize = 2048;

#[derive(Debug)]
struct Client {
    id: u64,
    tx: mpsc::Sender<WsMessage>,
    /// channel id → subscription id.
    subscriptions: HashMap<u16, u32>,
}

#[derive(Debug, Default)]
struct Shared {
    channels: Mutex<Vec<ChannelSpec>>,
    clients: Mutex<Vec<Client>>,
    next_client: AtomicU64,
    dropped: AtomicU64,
    sent: AtomicU64,
}

/// The running server (dropping it does not stop it; the runtime does).
#[derive(Clone, Debug)]
pub struct LiveView {
    shared: Arc<Shared>,
    addr: SocketAddr,
    name: String,
}

/// The scene's sink into a [`LiveView`].
#[derive(Debug)]
pub struct LiveSink {
    shared: Arc<Shared>,
    frame: Vec<u8>,
}

/// The `advertise` message of `channels`.
pub fn advertise(channels: &[ChannelSpec]) -> String {
    let b64 = base64::engine::general_purpose::STANDARD;
    let list: Vec<serde_json::Value> = channels
        .iter()
        .map(|c| {
            serde_json::json!({
                "id": c.id,
                "topic": c.topic,
                "encoding": c.message_encoding,
                "schemaName": c.schema_name,
                "schema": b64.encode(&c.schema),
                "schemaEncoding": c.schema_encoding,
            })
        })
        .collect();
    serde_json::json!({"op": "advertise", "channels": list}).to_string()
}

impl LiveView {
    /// Listens on `addr` (`127.0.0.1:8765`; port 0 picks one) on the
    /// current tokio runtime.
    pub async fn start(addr: &str, name: &str) -> std::io::Result<(LiveView, LiveSink)> {
        let listener = TcpListener::bind(addr).await?;
        let shared = Arc::new(Shared::default());
        let view = LiveView {
            shared: shared.clone(),
            addr: listener.local_addr()?,
            name: name.to_string(),
        };
        let accepting = view.clone();
        tokio::spawn(async move {
            loop {
                match listener.accept().await {
                    Ok((stream, peer)) => {
                        let v = accepting.clone();
                        tokio::spawn(async move {
                            if let Err(e) = v.serve(stream).await {
                                tracing::info!(%peer, error = %e, "viewer connection ended");
                            }
                        });
                    }
                    Err(e) => {
                        tracing::warn!(error = %e, "accept failed");
                        tokio::time::sleep(std::time::Duration::from_millis(100)).await;
                    }
                }
            }
        });
        let sink = LiveSink {
            shared,
            frame: Vec::with_capacity(4096),
        };
        Ok((view, sink))
    }

    /// Where it listens.
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.shared.clients.lock().map(|c| c.len()).unwrap_or(0)
    }

    /// Frames a slow client lost (its queue was full).
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }

    /// Frames queued to clients.
    pub fn sent(&self) -> u64 {
        self.shared.sent.load(Ordering::Relaxed)
    }

    async fn serve(&self, stream: TcpStream) -> anyhow::Result<()> {
        let peer = stream.peer_addr()?;
        let callback = |req: &Request, mut resp: Response| -> Result<Response, ErrorResponse> {
            let offered = req
                .headers()
                .get_all("sec-websocket-protocol")
                .iter()
                .filter_map(|v| v.to_str().ok())
                .flat_map(|v| v.split(','))
                .any(|p| p.trim() == SUBPROTOCOL);
            if !offered {
                let mut err = ErrorResponse::new(Some(format!(
                    "this server speaks the WebSocket subprotocol {SUBPROTOCOL} only"
                )));
                *err.status_mut() = StatusCode::BAD_REQUEST;
                return Err(err);
            }
            resp.headers_mut().insert(
                "sec-websocket-protocol",
                HeaderValue::from_static(SUBPROTOCOL),
            );
            Ok(resp)
        };
        let ws = tokio_tungstenite::accept_hdr_async(stream, callback).await?;
        let (mut write, mut read) = ws.split();
        let id = self.shared.next_client.fetch_add(1, Ordering::Relaxed);
        let (tx, mut rx) = mpsc::channel::<WsMessage>(CLIENT_QUEUE);
        let info = serde_json::json!({
            "op": "serverInfo",
            "name": self.name,
            "capabilities": [],
            "supportedEncodings": [],
            "metadata": {},
            "sessionId": format!("{}-{}", std::process::id(), id),
        });
        // serverInfo and the current channels go first, then the frames.
        write.send(WsMessage::text(info.to_string())).await?;
        {
            let channels = self.shared.channels.lock().expect("channels").clone();
            if !channels.is_empty() {
                write.send(WsMessage::text(advertise(&channels))).await?;
            }
            self.shared.clients.lock().expect("clients").push(Client {
                id,
                tx,
                subscriptions: HashMap::new(),
            });
        }
        tracing::info!(%peer, client = id, "viewer connected");
        let writer = tokio::spawn(async move {
            while let Some(m) = rx.recv().await {
                if write.send(m).await.is_err() {
                    break;
                }
            }
        });
        while let Some(msg) = read.next().await {
            let text = match msg? {
                WsMessage::Text(t) => t.to_string(),
                WsMessage::Close(_) => break,
                _ => continue,
            };
            self.handle(id, &text);
        }
        self.shared
            .clients
            .lock()
            .expect("clients")
            .retain(|c| c.id != id);
        writer.abort();
        tracing::info!(%peer, client = id, "viewer disconnected");
        Ok(())
    }

    /// A client's `subscribe` / `unsubscribe`; anything else is ignored.
    fn handle(&self, client: u64, text: &str) {
        let Ok(v) = serde_json::from_str::<serde_json::Value>(text) else {
            tracing::debug!(client, "viewer sent a message that is not JSON");
            return;
        };
        let mut clients = self.shared.clients.lock().expect("clients");
        let Some(c) = clients.iter_mut().find(|c| c.id == client) else {
            return;
        };
        match v.get("op").and_then(|o| o.as_str()) {
            Some("subscribe") => {
                for s in v["subscriptions"].as_array().into_iter().flatten() {
                    let (Some(sub), Some(ch)) = (s["id"].as_u64(), s["channelId"].as_u64()) else {
                        continue;
                    };
                    c.subscriptions.insert(ch as u16, sub as u32);
                }
            }
            Some("unsubscribe") => {
                let ids: Vec<u32> = v["subscriptionIds"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .filter_map(|x| x.as_u64().map(|x| x as u32))
                    .collect();
                c.subscriptions.retain(|_, sub| !ids.contains(sub));
            }
            _ => {}
        }
    }
}

impl SceneSink for LiveSink {
    fn channels(&mut self, channels: &[ChannelSpec]) -> Result<(), String> {
        *self.shared.channels.lock().expect("channels") = channels.to_vec();
        let text = advertise(channels);
        for c in self.shared.clients.lock().expect("clients").iter() {
            let _ = c.tx.try_send(WsMessage::text(text.clone()));
        }
        Ok(())
    }

    fn message(&mut self, channel: u16, log_time_ns: u64, data: &[u8]) -> Result<(), String> {
        let clients = self.shared.clients.lock().expect("clients");
        for c in clients.iter() {
            let Some(&sub) = c.subscriptions.get(&channel) else {
                continue;
            };
            self.frame.clear();
            self.frame.push(0x01);
            self.frame.extend_from_slice(&sub.to_le_bytes());
            self.frame.extend_from_slice(&log_time_ns.to_le_bytes());
            self.frame.extend_from_slice(data);
            match c.tx.try_send(WsMessage::binary(self.frame.clone())) {
                Ok(()) => self.shared.sent.fetch_add(1, Ordering::Relaxed),
                Err(_) => self.shared.dropped.fetch_add(1, Ordering::Relaxed),
            };
        }
        Ok(())
    }
}
