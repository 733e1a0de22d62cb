//! Hostile input for the Foxglove bridge, from a seed: service-call payloads (random bytes,
//! random JSON of random shape, near-valid requests mutated) and malformed WebSocket frames (bad
//! opcodes, truncated or lying service-call headers, text frames that are not the protocol's
//! JSON). Shared by `tests/foxglove_fuzz.rs` and `benches/bridge_fuzz.rs`; the same seed gives the
//! same input.

#![allow(dead_code)]

use std::net::TcpStream;
use std::time::Duration;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Map, Value};
use tungstenite::client::IntoClientRequest;
use tungstenite::Message;

/// Requests a person would type, the seeds of the near-valid inputs.
pub const VALID_FAULT: [&str; 6] = [
    r#"{"list": true}"#,
    r#"{"inject": "mb:all:power_loss", "at_s": 0.3}"#,
    r#"{"inject": "side_load:top:x:444.82"}"#,
    r#"{"inject": "sensor:probe.top_x:offset=0.5"}"#,
    r#"{"clear": 3}"#,
    r#"{"clear_all": true}"#,
];
pub const VALID_CONTROL: [&str; 6] = [
    r#"{"query": true}"#,
    r#"{"reset": true}"#,
    r#"{"pause": true}"#,
    r#"{"resume": true}"#,
    r#"{"set_speed_rev_per_min": 30000}"#,
    r#"{"take_over": "other"}"#,
];
const KEYS: [&str; 14] = [
    "list",
    "inject",
    "at_s",
    "clear",
    "clear_all",
    "query",
    "reset",
    "pause",
    "resume",
    "set_speed_rev_per_min",
    "take_over",
    "op",
    "__proto__",
    "",
];
const NASTY: [&str; 14] = [
    "NaN",
    "-NaN",
    "Infinity",
    "-Infinity",
    "1e999",
    "mb:all:power_loss@NaN",
    "mb:all:power_loss@1e400",
    "side_load:top:x:inf",
    "sensor:probe.top_x:offset=NaN",
    "mb::",
    ":::::",
    "\u{0}\u{1}\u{7f}",
    "ΩΩΩ\u{202e}",
    "mb:all:power_loss@-1",
];

/// The input generator.
pub struct Fuzz {
    rng: ChaCha8Rng,
}

impl Fuzz {
    pub fn new(seed: u64) -> Fuzz {
        Fuzz { rng: ChaCha8Rng::seed_from_u64(seed) }
    }

    fn string(&mut self) -> String {
        match self.rng.gen_range(0..6) {
            0 => NASTY[self.rng.gen_range(0..NASTY.len())].to_string(),
            1 => KEYS[self.rng.gen_range(0..KEYS.len())].to_string(),
            // Very long: up to 64 KiB.
            2 => "x".repeat(self.rng.gen_range(1_000..65_536)),
            3 => (0..self.rng.gen_range(0..40)).map(|_| self.rng.gen::<char>()).collect(),
            4 => VALID_FAULT[self.rng.gen_range(0..VALID_FAULT.len())].to_string(),
            _ => (0..self.rng.gen_range(0..20)).map(|_| self.rng.gen_range(b' '..=b'~') as char).collect(),
        }
    }

    fn number(&mut self) -> Value {
        match self.rng.gen_range(0..8) {
            0 => json!(u64::MAX),
            1 => json!(i64::MIN),
            2 => json!(f64::MAX),
            3 => json!(-f64::MIN_POSITIVE),
            4 => json!(4_294_967_296u64),
            5 => json!(-1),
            6 => json!(self.rng.gen::<f64>() * 10f64.powi(self.rng.gen_range(-300..300))),
            _ => json!(self.rng.gen_range(0..10)),
        }
    }

    /// A random JSON value, nested up to `depth`.
    pub fn value(&mut self, depth: u32) -> Value {
        let leaf = depth == 0 || self.rng.gen_bool(0.4);
        match self.rng.gen_range(0..if leaf { 5 } else { 7 }) {
            0 => Value::Null,
            1 => Value::Bool(self.rng.gen()),
            2 | 3 => self.number(),
            4 => Value::String(self.string()),
            5 => Value::Array((0..self.rng.gen_range(0..6)).map(|_| self.value(depth - 1)).collect()),
            _ => {
                let mut m = Map::new();
                for _ in 0..self.rng.gen_range(0..6) {
                    let k = if self.rng.gen_bool(0.7) {
                        KEYS[self.rng.gen_range(0..KEYS.len())].to_string()
                    } else {
                        self.string()
                    };
                    let v = self.value(depth - 1);
                    m.insert(k, v);
                }
                Value::Object(m)
            }
        }
    }

    /// A valid request, mutated: a byte flipped, inserted or cut, a value of the wrong type, an
    /// extra key, or the text truncated.
    fn near_valid(&mut self) -> Vec<u8> {
        let pool: &[&str] = if self.rng.gen() { &VALID_FAULT } else { &VALID_CONTROL };
        let text = pool[self.rng.gen_range(0..pool.len())];
        match self.rng.gen_range(0..6) {
            0 => {
                let mut b = text.as_bytes().to_vec();
                let i = self.rng.gen_range(0..b.len());
                b[i] ^= 1 << self.rng.gen_range(0..8);
                b
            }
            1 => {
                let mut b = text.as_bytes().to_vec();
                let i = self.rng.gen_range(0..=b.len());
                b.insert(i, self.rng.gen());
                b
            }
            2 => text.as_bytes()[..self.rng.gen_range(0..text.len())].to_vec(),
            3 | 4 => {
                let mut v: Value = serde_json::from_str(text).expect("the seeds are JSON");
                let m = v.as_object_mut().expect("the seeds are objects");
                let k = m.keys().next().cloned().unwrap_or_default();
                if self.rng.gen() {
                    m.insert(k, self.value(3));
                } else {
                    let extra = KEYS[self.rng.gen_range(0..KEYS.len())].to_string();
                    m.insert(extra, self.value(2));
                }
                v.to_string().into_bytes()
            }
            _ => text.as_bytes().to_vec(),
        }
    }

    /// One service call's encoding and payload.
    pub fn payload(&mut self) -> (String, Vec<u8>) {
        let encoding = match self.rng.gen_range(0..10) {
            0 => "protobuf".to_string(),
            1 => ["", "cbor", "JSON", "json\u{0}", "ros1msg"][self.rng.gen_range(0..5)].to_string(),
            _ => "json".to_string(),
        };
        let payload = match self.rng.gen_range(0..4) {
            0 => (0..self.rng.gen_range(0..512)).map(|_| self.rng.gen()).collect(),
            1 => self.value(6).to_string().into_bytes(),
            _ => self.near_valid(),
        };
        (encoding, payload)
    }

    /// A WebSocket frame that is not a well-formed message of the protocol, or one that names
    /// what does not exist (services in `service_ids` and others).
    pub fn frame(&mut self, service_ids: &[u32]) -> Message {
        match self.rng.gen_range(0..8) {
            0 => Message::binary(
                (0..self.rng.gen_range(0..64)).map(|_| self.rng.gen::<u8>()).collect::<Vec<u8>>(),
            ),
            1 | 2 => {
                // A service call whose header lies: random service and call ids, an encoding
                // length past the end or none, truncated anywhere.
                let mut b = vec![2u8];
                let sid = if self.rng.gen() && !service_ids.is_empty() {
                    service_ids[self.rng.gen_range(0..service_ids.len())]
                } else {
                    self.rng.gen()
                };
                b.extend(sid.to_le_bytes());
                b.extend(self.rng.gen::<u32>().to_le_bytes());
                let enc_len: u32 = if self.rng.gen() { self.rng.gen() } else { 4 };
                b.extend(enc_len.to_le_bytes());
                b.extend(b"json");
                b.extend(self.near_valid());
                let cut = self.rng.gen_range(0..=b.len());
                b.truncate(if self.rng.gen() { cut } else { b.len() });
                Message::binary(b)
            }
            3 => Message::text(self.string()),
            4 => {
                let op = [
                    "subscribe",
                    "unsubscribe",
                    "advertise",
                    "unadvertise",
                    "callService",
                    "getParameters",
                    "setParameters",
                    "subscribeParameterUpdates",
                    "fetchAsset",
                    "subscribeConnectionGraph",
                    "",
                    "\u{0}",
                ][self.rng.gen_range(0..12)];
                let mut m = match self.value(3) {
                    Value::Object(m) => m,
                    other => Map::from_iter([("subscriptions".to_string(), other)]),
                };
                m.insert("op".into(), json!(op));
                Message::text(Value::Object(m).to_string())
            }
            5 => Message::text(self.value(5).to_string()),
            6 => Message::Ping(vec![self.rng.gen(); self.rng.gen_range(0..125)].into()),
            _ => {
                // A well-formed subscription to channels that do not exist, or twice to one.
                let id: u32 = self.rng.gen_range(0..4);
                Message::text(json!({"op": "subscribe", "subscriptions": [{"id": id, "channelId": self.rng.gen::<u32>()}, {"id": id, "channelId": 0}]}).to_string())
            }
        }
    }
}

/// A raw WebSocket connection to a bridge, speaking the Foxglove subprotocol only in its
/// handshake: what [`Fuzz::frame`] sends goes out as is.
pub struct Raw {
    ws: tungstenite::WebSocket<TcpStream>,
}

impl Raw {
    pub fn connect(port: u16) -> Result<Raw, String> {
        let stream = TcpStream::connect(("127.0.0.1", port)).map_err(|e| format!("connect: {e}"))?;
        stream.set_read_timeout(Some(Duration::from_millis(1))).map_err(|e| e.to_string())?;
        stream.set_nodelay(true).map_err(|e| e.to_string())?;
        let mut req = format!("ws://127.0.0.1:{port}").into_client_request().map_err(|e| e.to_string())?;
        req.headers_mut()
            .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().expect("a header value"));
        let (ws, _) = tungstenite::client(req, stream).map_err(|e| format!("handshake: {e}"))?;
        Ok(Raw { ws })
    }

    /// Sends `m`; Err when the server has closed the connection.
    pub fn send(&mut self, m: Message) -> Result<(), String> {
        self.ws.send(m).map_err(|e| e.to_string())
    }

    /// Reads what the server sent until it is quiet for a moment (so its replies never fill the
    /// socket); Err when it has closed the connection.
    pub fn drain(&mut self) -> Result<(), String> {
        loop {
            match self.ws.read() {
                Ok(Message::Close(_)) => return Err("closed by the server".into()),
                Ok(_) => {}
                Err(tungstenite::Error::Io(e))
                    if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) =>
                {
                    return Ok(())
                }
                Err(e) => return Err(e.to_string()),
            }
        }
    }

    /// Sends `m`, reading what is waiting every `every` frames (`i` counts them).
    pub fn send_and_sometimes_drain(&mut self, m: Message, i: u64, every: u64) -> Result<(), String> {
        self.send(m)?;
        if i % every == every - 1 {
            self.drain()?;
        }
        Ok(())
    }
}
