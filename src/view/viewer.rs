//! A minimal blocking Foxglove WebSocket viewer: what the bridge's tests and benchmark connect
//! with, and a smoke check for a bridge anywhere (`foxglove-bridge --check`).
//!
//! It speaks the `foxglove.sdk.v1` subprotocol with the SDK's own protocol types, reads the server
//! info, channel and service advertisements, subscribes, and calls services. It decodes nothing
//! itself: messages come out as the channel's bytes, with the schema the channel was advertised
//! with.

use std::collections::HashMap;
use std::net::TcpStream;
use std::time::{Duration, Instant};

use foxglove::ws_protocol::client::{ServiceCallRequest, Subscribe, Subscription};
use foxglove::ws_protocol::server::ServerMessage;
use foxglove::ws_protocol::{BinaryMessage, JsonMessage};
use tungstenite::client::IntoClientRequest;
use tungstenite::Message;

/// Why the viewer could not connect, or what the server did that it did not expect.
#[derive(Debug, thiserror::Error)]
pub enum ViewerError {
    #[error("connecting to {addr}: {source}")]
    Connect { addr: String, source: std::io::Error },
    #[error("viewer socket: {0}")]
    Io(#[from] std::io::Error),
    #[error("viewer connection: {0}")]
    WebSocket(#[from] tungstenite::Error),
    #[error("{0}")]
    Protocol(String),
}

pub type Result<T, E = ViewerError> = std::result::Result<T, E>;

macro_rules! protocol {
    ($($t:tt)*) => { ViewerError::Protocol(format!($($t)*)) };
}

/// The subprotocol the viewer asks for.
pub const SUBPROTOCOL: &str = "foxglove.sdk.v1";

/// An advertised channel.
#[derive(Debug, Clone)]
pub struct Channel {
    pub id: u64,
    pub topic: String,
    pub encoding: String,
    pub schema_name: String,
    /// The schema's bytes, decoded from the advertisement (a FileDescriptorSet for protobuf).
    pub schema: Vec<u8>,
}

/// Something the server sent.
#[derive(Debug)]
pub enum Got {
    /// A message on a subscribed topic.
    Data { topic: String, data: Vec<u8> },
    /// The answer to a service call: the response's encoding and bytes, or the failure message.
    Reply { call_id: u32, result: Result<(String, Vec<u8>), String> },
    /// Anything else (status, time, a late advertisement, which the viewer takes in, …).
    Other,
}

/// A connected viewer.
pub struct Viewer {
    ws: tungstenite::WebSocket<TcpStream>,
    /// The server info's metadata.
    pub info: HashMap<String, String>,
    pub channels: Vec<Channel>,
    /// Service ids by name.
    pub services: HashMap<String, u32>,
    subscriptions: HashMap<u32, String>,
    next_call: u32,
}

impl Viewer {
    /// Connects to `host:port` and reads until the server info and at least `channels` channels
    /// and `services` services have been advertised, for up to `timeout`.
    pub fn connect(
        host: &str,
        port: u16,
        channels: usize,
        services: usize,
        timeout: Duration,
    ) -> Result<Self> {
        let stream = TcpStream::connect((host, port))
            .map_err(|source| ViewerError::Connect { addr: format!("{host}:{port}"), source })?;
        stream.set_read_timeout(Some(Duration::from_millis(200)))?;
        stream.set_nodelay(true)?;
        let mut req = format!("ws://{host}:{port}").into_client_request()?;
        req.headers_mut().insert(
            "Sec-WebSocket-Protocol",
            SUBPROTOCOL.parse().map_err(|e| protocol!("subprotocol header: {e}"))?,
        );
        let (ws, resp) =
            tungstenite::client(req, stream).map_err(|e| protocol!("WebSocket handshake: {e}"))?;
        let chosen = resp.headers().get("Sec-WebSocket-Protocol").and_then(|v| v.to_str().ok());
        if chosen != Some(SUBPROTOCOL) {
            return Err(protocol!("the server chose subprotocol {chosen:?}, not {SUBPROTOCOL}"));
        }
        let mut v = Viewer {
            ws,
            info: HashMap::new(),
            channels: Vec::new(),
            services: HashMap::new(),
            subscriptions: HashMap::new(),
            next_call: 1,
        };
        let mut have_info = false;
        let start = Instant::now();
        while !(have_info && v.channels.len() >= channels && v.services.len() >= services) {
            if start.elapsed() > timeout {
                return Err(protocol!(
                    "advertisements incomplete after {:.0} s: info {have_info}, {} channels, {} services",
                    timeout.as_secs_f64(),
                    v.channels.len(),
                    v.services.len()
                ));
            }
            let Some(Message::Text(text)) = v.read()? else { continue };
            let m =
                ServerMessage::parse_json(text.as_str()).map_err(|e| protocol!("a server message: {e}"))?;
            if let ServerMessage::ServerInfo(i) = m {
                v.info = i.metadata;
                have_info = true;
            } else {
                v.absorb(m)?;
            }
        }
        Ok(v)
    }

    /// Takes in an advertisement; false for any other message.
    fn absorb(&mut self, m: ServerMessage<'_>) -> Result<bool> {
        match m {
            ServerMessage::Advertise(a) => {
                for c in a.channels {
                    let schema = c
                        .decode_schema()
                        .map_err(|e| protocol!("{}: schema does not decode: {e:?}", c.topic))?;
                    self.channels.push(Channel {
                        id: c.id,
                        topic: c.topic.to_string(),
                        encoding: c.encoding.to_string(),
                        schema_name: c.schema_name.to_string(),
                        schema,
                    });
                }
            }
            ServerMessage::AdvertiseServices(s) => {
                for s in s.services {
                    self.services.insert(s.name.to_string(), s.id);
                }
            }
            _ => return Ok(false),
        }
        Ok(true)
    }

    /// Closes the connection with the WebSocket closing handshake.
    pub fn close(mut self) -> Result<()> {
        self.ws.close(None)?;
        // Read until the server's close frame (at most 25 silences of 200 ms).
        for _ in 0..25 {
            match self.ws.read() {
                Err(tungstenite::Error::Io(e))
                    if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
                Err(_) => break,
                Ok(_) => {}
            }
        }
        Ok(())
    }

    /// The next WebSocket message, or None after 200 ms of silence.
    fn read(&mut self) -> Result<Option<Message>> {
        match self.ws.read() {
            Ok(m) => Ok(Some(m)),
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) =>
            {
                Ok(None)
            }
            Err(e) => Err(protocol!("viewer connection: {e}")),
        }
    }

    pub fn channel(&self, topic: &str) -> Result<&Channel> {
        self.channels.iter().find(|c| c.topic == topic).ok_or_else(|| protocol!("{topic} is not advertised"))
    }

    /// Subscribes to `topics`.
    pub fn subscribe(&mut self, topics: &[&str]) -> Result<()> {
        let mut subs = Vec::new();
        for t in topics {
            let sid = self.subscriptions.len() as u32 + 1;
            subs.push(Subscription::new(sid, self.channel(t)?.id));
            self.subscriptions.insert(sid, t.to_string());
        }
        self.ws.send(Message::text(Subscribe::new(subs).to_string()))?;
        Ok(())
    }

    /// What the server sent next, or None after 200 ms of silence.
    pub fn next_message(&mut self) -> Result<Option<Got>> {
        let Some(msg) = self.read()? else { return Ok(None) };
        let parse = |e| protocol!("a server message: {e}");
        Ok(Some(match msg {
            Message::Binary(b) => {
                match ServerMessage::parse_binary(&b).map_err(parse)? {
                    ServerMessage::MessageData(m) => Got::Data {
                        topic: self.subscriptions.get(&m.subscription_id).cloned().ok_or_else(|| {
                            protocol!("data for unknown subscription {}", m.subscription_id)
                        })?,
                        data: m.data.to_vec(),
                    },
                    ServerMessage::ServiceCallResponse(r) => Got::Reply {
                        call_id: r.call_id,
                        result: Ok((r.encoding.to_string(), r.payload.to_vec())),
                    },
                    _ => Got::Other,
                }
            }
            Message::Text(t) => match ServerMessage::parse_json(t.as_str()).map_err(parse)? {
                ServerMessage::ServiceCallFailure(f) => {
                    Got::Reply { call_id: f.call_id, result: Err(f.message) }
                }
                other => {
                    self.absorb(other)?;
                    Got::Other
                }
            },
            _ => Got::Other,
        }))
    }

    /// Calls `service` and waits up to `timeout` for its answer (data arriving meanwhile is
    /// dropped): Ok with the response's encoding and bytes, or Err with the server's message.
    pub fn call(
        &mut self,
        service: &str,
        encoding: &str,
        payload: &[u8],
        timeout: Duration,
    ) -> Result<Result<(String, Vec<u8>), String>> {
        let service_id =
            *self.services.get(service).ok_or_else(|| protocol!("service {service} is not advertised"))?;
        let call_id = self.next_call;
        self.next_call += 1;
        let req = ServiceCallRequest {
            service_id,
            call_id,
            encoding: encoding.into(),
            payload: payload.to_vec().into(),
        };
        self.ws.send(Message::binary(req.to_bytes()))?;
        let start = Instant::now();
        while start.elapsed() < timeout {
            if let Some(Got::Reply { call_id: c, result }) = self.next_message()? {
                if c == call_id {
                    return Ok(result);
                }
            }
        }
        Err(protocol!("no answer to the {service} call within {:.0} s", timeout.as_secs_f64()))
    }
}
