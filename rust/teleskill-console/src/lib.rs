//! `teleskill console`: the operator's web console (thesis §3.2, §3.4, §7.4: visual feedback of
//! force and tracking, online tuning of gains and modes) over the LCM stream of a robot, the
//! simulator or a replayed log.
//!
//! One process, std threads, no async runtime: an accept thread, one thread per connection
//! (bounded by [`ConsoleConfig::max_connections`]), a 50 Hz ticker that renders one snapshot for
//! all viewers, and the source (a live LCM subscription or a log player). WebSocket framing is
//! `tungstenite`'s; the HTTP requests are parsed with `httparse`. A few dozen viewers at 50 Hz
//! need no async runtime, and the build stays small.
//!
//! Safety by default:
//! - it listens on loopback unless told otherwise, and a non-loopback listener needs a token
//!   that every HTTP and WebSocket request must carry (`?token=`, `Authorization: Bearer` or the
//!   `tsk_token` cookie), compared in constant time;
//! - one session owns the controls, every other is read-only;
//! - a stale live stream (no robot state for [`stream::STALE_AFTER`] s) forwards no command;
//! - commands are rate limited here and validated again, against its own bounds, by the
//!   controller side ([`teleskill_lcm::OperatorCommand`] → `teleskill_robot::operator`), which
//!   ramps what it accepts and answers in `operator_status_t`;
//! - requests, headers and WebSocket messages are size-bounded; a malformed or oversized
//!   message is refused (the message, or for an oversized frame the connection) and the server
//!   keeps serving.

pub mod stream;

use serde_json::{json, Value};
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicI64, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};
use stream::{Latest, Replay, Shared, OPERATOR_MODES};
use teleskill_lcm::OperatorCommand;
use tungstenite::protocol::{Role, WebSocketConfig};
use tungstenite::{Message, Utf8Bytes, WebSocket};

/// The page, served at `/` (one static file, no build step).
pub const PAGE: &str = include_str!("page.html");

/// Longest HTTP request head read [bytes]; most headers parsed.
const MAX_HEAD: usize = 8192;
const MAX_HEADERS: usize = 32;
/// Largest WebSocket message or frame a viewer may send [bytes].
pub const MAX_MESSAGE: usize = 4096;
/// Largest camera frame served [bytes].
pub const MAX_FRAME: u64 = 16 << 20;
/// Shortest time between two commands of one session [s].
pub const COMMAND_INTERVAL: f64 = 0.05;

/// Where the stream comes from.
#[derive(Debug, Clone)]
pub enum Source {
    /// A live LCM bus (`None`: `LCM_DEFAULT_URL`, else LCM's default).
    Live { url: Option<String> },
    /// An LCM log, replayed with a time slider.
    Replay { path: String },
}

#[derive(Debug, Clone)]
pub struct ConsoleConfig {
    pub source: Source,
    pub listen: SocketAddr,
    /// Required on every request when set; must be set for a non-loopback `listen`.
    pub token: Option<String>,
    /// Channel prefix (`TELESKILL_`).
    pub prefix: String,
    /// Snapshot rate [Hz].
    pub rate_hz: f64,
    /// Open connections at most (HTTP and WebSocket together).
    pub max_connections: usize,
    /// A camera frame file (JPEG or PNG) that an image source keeps overwriting, e.g. an OpenCV
    /// capture loop with `cv::imwrite` (write to a temporary name and rename, so a reader never
    /// sees half a frame); served at `/camera`, re-read on every request.
    pub camera: Option<String>,
}

impl ConsoleConfig {
    pub fn new(source: Source) -> Self {
        ConsoleConfig { source, listen: SocketAddr::from(([127, 0, 0, 1], 8080)), token: None, prefix: "TELESKILL_".into(), rate_hz: 50.0, max_connections: 128, camera: None }
    }
}

/// 32 hex digits from the kernel's random source.
pub fn random_token() -> Result<String, String> {
    let mut b = [0u8; 16];
    std::fs::File::open("/dev/urandom").and_then(|mut f| f.read_exact(&mut b)).map_err(|e| format!("/dev/urandom: {e}"))?;
    Ok(b.iter().map(|x| format!("{x:02x}")).collect())
}

fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// The latest rendered snapshot and its generation.
struct Frame {
    generation: u64,
    /// The snapshot without the session field (`/snapshot.json`).
    body: Utf8Bytes,
    /// Who held the controls when it was rendered, and the two WebSocket texts: for that owner
    /// (`you_own` true) and for every other viewer. Rendered once per tick; a session sends a
    /// shared copy, never its own.
    owner: Option<u64>,
    for_owner: Utf8Bytes,
    for_viewer: Utf8Bytes,
}

struct Hub {
    cfg: ConsoleConfig,
    /// The port actually bound (the configured one may be 0).
    port: u16,
    latest: Shared,
    replay: Option<Mutex<Replay>>,
    frame: Mutex<Frame>,
    tick: Condvar,
    owner: Mutex<Option<u64>>,
    next_session: AtomicU64,
    connections: AtomicUsize,
    seq: AtomicI64,
    /// Publishes operator commands (live source only).
    command_out: Option<Mutex<teleskill_lcm::Lcm>>,
    command_channel: std::ffi::CString,
}

/// A running console.
pub struct Console {
    addr: SocketAddr,
    token: Option<String>,
    accept: std::thread::JoinHandle<()>,
}

impl Console {
    /// Validates `cfg`, opens the source and the listener, and starts serving.
    pub fn start(mut cfg: ConsoleConfig) -> Result<Console, String> {
        if !(cfg.rate_hz.is_finite() && (1.0..=200.0).contains(&cfg.rate_hz)) {
            return Err(format!("rate {} Hz: must be in [1, 200]", cfg.rate_hz));
        }
        if !(1..=4096).contains(&cfg.max_connections) {
            return Err(format!("max connections {}: must be in 1..=4096", cfg.max_connections));
        }
        if cfg.prefix.is_empty() || cfg.prefix.len() > 64 || !cfg.prefix.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return Err(format!("prefix '{}': 1-64 characters of A-Z, a-z, 0-9 and _", cfg.prefix));
        }
        if let Some(t) = &cfg.token {
            if t.len() < 8 || t.len() > 256 || !t.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_') {
                return Err("token: 8-256 characters of A-Z, a-z, 0-9, - and _".into());
            }
        }
        if !cfg.listen.ip().is_loopback() && cfg.token.is_none() {
            cfg.token = Some(random_token()?);
        }
        let latest: Shared = Arc::new(Mutex::new(Latest::default()));
        // bind first: a failed bind must not leave a source thread behind
        let listener = TcpListener::bind(cfg.listen).map_err(|e| format!("listen {}: {e}", cfg.listen))?;
        let addr = listener.local_addr().map_err(|e| e.to_string())?;
        let (replay, command_out) = match &cfg.source {
            Source::Live { url } => {
                stream::spawn_live(url.as_deref(), &cfg.prefix, latest.clone())?;
                (None, Some(Mutex::new(teleskill_lcm::Lcm::new(url.as_deref()).map_err(|e| e.to_string())?)))
            }
            Source::Replay { path } => (Some(Mutex::new(Replay::load(path, &cfg.prefix)?)), None),
        };
        let command_channel = std::ffi::CString::new(format!("{}OPERATOR_COMMAND", cfg.prefix)).map_err(|e| e.to_string())?;
        let token = cfg.token.clone();
        let hub = Arc::new(Hub {
            cfg,
            port: addr.port(),
            latest,
            replay,
            frame: Mutex::new(Frame { generation: 0, body: "{}".into(), owner: None, for_owner: "{}".into(), for_viewer: "{}".into() }),
            tick: Condvar::new(),
            owner: Mutex::new(None),
            next_session: AtomicU64::new(1),
            connections: AtomicUsize::new(0),
            seq: AtomicI64::new(0),
            command_out,
            command_channel,
        });
        let h = hub.clone();
        std::thread::Builder::new().name("console-tick".into()).spawn(move || ticker(&h)).map_err(|e| e.to_string())?;
        let accept = std::thread::Builder::new().name("console-accept".into()).spawn(move || accept_loop(listener, hub)).map_err(|e| e.to_string())?;
        Ok(Console { addr, token, accept })
    }

    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }
    pub fn token(&self) -> Option<&str> {
        self.token.as_deref()
    }
    /// Serves until the process ends.
    pub fn wait(self) {
        let _ = self.accept.join();
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// Renders the common part of the snapshot at the configured rate and wakes the sessions.
fn ticker(hub: &Hub) {
    let period = Duration::from_secs_f64(1.0 / hub.cfg.rate_hz);
    let mut due = Instant::now();
    loop {
        due += period;
        match due.checked_duration_since(Instant::now()) {
            Some(d) => std::thread::sleep(d),
            // behind (a stall): start the schedule again from now instead of bursting
            None => due = Instant::now(),
        }
        let now = Instant::now();
        let mut body = {
            let mut l = lock(&hub.latest);
            let replay = hub.replay.as_ref().map(|r| {
                let mut r = lock(r);
                r.advance(&mut l, now);
                json!({"start": r.start(), "end": r.end(), "t": r.time(now), "playing": r.playing()})
            });
            let mut v = l.to_json();
            let age = l.age(now);
            let stale = hub.replay.is_none() && l.stale(now);
            v["age"] = json!(age);
            v["stale"] = json!(stale);
            v["replay"] = replay.unwrap_or(Value::Null);
            v
        };
        body["type"] = json!("snapshot");
        let owner = *lock(&hub.owner);
        body["owner"] = json!(owner);
        let text = body.to_string();
        // the body is an object: the session field goes in front
        let with = |you_own: bool| Utf8Bytes::from(format!("{{\"you_own\":{you_own},{}", &text[1..]));
        let (for_owner, for_viewer) = (with(true), with(false));
        let mut f = lock(&hub.frame);
        f.generation += 1;
        (f.body, f.owner, f.for_owner, f.for_viewer) = (text.into(), owner, for_owner, for_viewer);
        hub.tick.notify_all();
    }
}

fn accept_loop(listener: TcpListener, hub: Arc<Hub>) {
    for conn in listener.incoming() {
        let Ok(stream) = conn else { continue };
        if hub.connections.fetch_add(1, Ordering::AcqRel) >= hub.cfg.max_connections {
            hub.connections.fetch_sub(1, Ordering::AcqRel);
            // one try, never blocking the accept loop
            let mut s = stream;
            let _ = s.set_nonblocking(true);
            let _ = respond(&mut s, 503, "text/plain", b"too many connections\n");
            continue;
        }
        let h = hub.clone();
        // the slot is given back when the connection's thread ends, by return or by panic
        let slot = ConnectionSlot(hub.clone());
        let spawned = std::thread::Builder::new().name("console-conn".into()).spawn(move || {
            let _slot = slot;
            serve_connection(stream, &h);
        });
        drop(spawned);
    }
}

/// One open connection counted in [`Hub::connections`], released on drop.
struct ConnectionSlot(Arc<Hub>);

impl Drop for ConnectionSlot {
    fn drop(&mut self) {
        self.0.connections.fetch_sub(1, Ordering::AcqRel);
    }
}

/// The controls held by a session are released when it ends, by return or by panic.
struct OwnerRelease<'a> {
    hub: &'a Hub,
    session: u64,
}

impl Drop for OwnerRelease<'_> {
    fn drop(&mut self) {
        let mut owner = lock(&self.hub.owner);
        if *owner == Some(self.session) {
            *owner = None;
        }
    }
}

fn respond(s: &mut TcpStream, code: u16, content_type: &str, body: &[u8]) -> std::io::Result<()> {
    let reason = match code {
        200 => "OK",
        400 => "Bad Request",
        401 => "Unauthorized",
        404 => "Not Found",
        403 => "Forbidden",
        405 => "Method Not Allowed",
        408 => "Request Timeout",
        431 => "Request Header Fields Too Large",
        503 => "Service Unavailable",
        _ => "Error",
    };
    let head = format!(
        "HTTP/1.1 {code} {reason}\r\nContent-Type: {content_type}\r\nContent-Length: {}\r\nCache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\nX-Frame-Options: DENY\r\nConnection: close\r\n\r\n",
        body.len()
    );
    s.write_all(head.as_bytes())?;
    s.write_all(body)?;
    s.flush()
}

/// Reads the request head (up to the blank line), bounded by [`MAX_HEAD`].
/// The whole head must arrive within this time (a client that trickles bytes cannot hold a
/// connection slot).
const HEAD_DEADLINE: Duration = Duration::from_secs(5);

fn read_head(s: &mut TcpStream) -> Result<Vec<u8>, u16> {
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 1024];
    let deadline = Instant::now() + HEAD_DEADLINE;
    loop {
        let left = deadline.checked_duration_since(Instant::now()).filter(|d| !d.is_zero()).ok_or(408u16)?;
        s.set_read_timeout(Some(left)).map_err(|_| 400u16)?;
        let n = s.read(&mut chunk).map_err(|_| 408u16)?;
        if n == 0 {
            return Err(400);
        }
        buf.extend_from_slice(&chunk[..n]);
        if let Some(end) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            buf.truncate(end + 4);
            return Ok(buf);
        }
        if buf.len() > MAX_HEAD {
            return Err(431);
        }
    }
}

struct Request {
    method: String,
    path: String,
    query: String,
    headers: Vec<(String, String)>,
}

impl Request {
    fn header(&self, name: &str) -> Option<&str> {
        self.headers.iter().find(|(n, _)| n.eq_ignore_ascii_case(name)).map(|(_, v)| v.as_str())
    }
    fn query_param(&self, name: &str) -> Option<&str> {
        self.query.split('&').filter_map(|kv| kv.split_once('=')).find(|(k, _)| *k == name).map(|(_, v)| v)
    }
    /// The token the request carries, from the query, a bearer header or the cookie.
    fn token(&self) -> Option<&str> {
        self.query_param("token")
            .or_else(|| self.header("authorization").and_then(|v| v.strip_prefix("Bearer ")))
            .or_else(|| self.header("cookie").and_then(|c| c.split(';').map(str::trim).find_map(|kv| kv.strip_prefix("tsk_token="))))
    }
}

fn parse_head(head: &[u8]) -> Result<Request, u16> {
    let mut headers = [httparse::EMPTY_HEADER; MAX_HEADERS];
    let mut req = httparse::Request::new(&mut headers);
    match req.parse(head) {
        Ok(httparse::Status::Complete(_)) => {}
        Err(httparse::Error::TooManyHeaders) => return Err(431),
        _ => return Err(400),
    }
    let target = req.path.ok_or(400u16)?;
    let (path, query) = target.split_once('?').unwrap_or((target, ""));
    Ok(Request {
        method: req.method.ok_or(400u16)?.to_string(),
        path: path.to_string(),
        query: query.to_string(),
        headers: req.headers.iter().map(|h| (h.name.to_string(), String::from_utf8_lossy(h.value).into_owned())).collect(),
    })
}

/// Whether an HTTP `Host` names this machine's loopback with `port`.
fn loopback_host(host: Option<&str>, port: u16) -> bool {
    let Some(h) = host else { return false };
    ["127.0.0.1", "localhost", "[::1]"].iter().any(|name| h == format!("{name}:{port}"))
}

fn serve_connection(mut s: TcpStream, hub: &Arc<Hub>) {
    let _ = s.set_write_timeout(Some(Duration::from_secs(2)));
    let _ = s.set_nodelay(true);
    let req = match read_head(&mut s).and_then(|h| parse_head(&h)) {
        Ok(r) => r,
        Err(code) => {
            let _ = respond(&mut s, code, "text/plain", b"malformed or oversized request\n");
            return;
        }
    };
    if let Some(expected) = &hub.cfg.token {
        if !req.token().is_some_and(|t| constant_time_eq(t.as_bytes(), expected.as_bytes())) {
            let _ = respond(&mut s, 401, "text/plain", b"this console needs its token: open the URL it printed at start\n");
            return;
        }
    } else if !loopback_host(req.header("host"), hub.port) {
        // no token (loopback): only this machine's own names, so a page a browser loaded from
        // elsewhere cannot reach the console through DNS rebinding
        let _ = respond(&mut s, 403, "text/plain", b"Host must be 127.0.0.1, localhost or [::1] with this console's port\n");
        return;
    }
    // a WebSocket opened by a page of another site carries that site's Origin: refused
    if let Some(origin) = req.header("origin") {
        if req.header("host").map_or(true, |h| origin != format!("http://{h}")) {
            let _ = respond(&mut s, 403, "text/plain", b"cross-origin requests are refused\n");
            return;
        }
    }
    if req.method != "GET" {
        let _ = respond(&mut s, 405, "text/plain", b"only GET\n");
        return;
    }
    match req.path.as_str() {
        "/" | "/index.html" => {
            let _ = respond(&mut s, 200, "text/html; charset=utf-8", PAGE.as_bytes());
        }
        "/snapshot.json" => {
            let body = lock(&hub.frame).body.clone();
            let _ = respond(&mut s, 200, "application/json", body.as_bytes());
        }
        "/ws" => websocket(s, &req, hub),
        "/camera" => camera(&mut s, hub),
        _ => {
            let _ = respond(&mut s, 404, "text/plain", b"not found\n");
        }
    }
}

/// The current camera frame, checked: at most [`MAX_FRAME`] bytes, a JPEG or PNG by its magic.
fn camera(s: &mut TcpStream, hub: &Hub) {
    let Some(path) = &hub.cfg.camera else {
        let _ = respond(s, 404, "text/plain", b"no image source configured (--camera FILE)\n");
        return;
    };
    let frame = std::fs::File::open(path).and_then(|f| {
        let size = f.metadata()?.len();
        if size > MAX_FRAME {
            return Err(std::io::Error::other(format!("frame of {size} bytes, at most {MAX_FRAME}")));
        }
        let mut buf = Vec::with_capacity(size as usize);
        f.take(MAX_FRAME).read_to_end(&mut buf)?;
        Ok(buf)
    });
    match frame {
        Ok(b) if b.starts_with(&[0xFF, 0xD8, 0xFF]) => {
            let _ = respond(s, 200, "image/jpeg", &b);
        }
        Ok(b) if b.starts_with(b"\x89PNG\r\n\x1a\n") => {
            let _ = respond(s, 200, "image/png", &b);
        }
        Ok(_) => {
            let _ = respond(s, 503, "text/plain", b"the camera file is not a JPEG or PNG frame\n");
        }
        Err(e) => {
            let _ = respond(s, 503, "text/plain", format!("no camera frame: {e}\n").as_bytes());
        }
    }
}

fn websocket(mut s: TcpStream, req: &Request, hub: &Arc<Hub>) {
    let key = match (req.header("upgrade"), req.header("sec-websocket-key"), req.header("sec-websocket-version")) {
        (Some(u), Some(k), Some("13")) if u.eq_ignore_ascii_case("websocket") => k.trim().to_string(),
        _ => {
            let _ = respond(&mut s, 400, "text/plain", b"a WebSocket upgrade (version 13) is expected here\n");
            return;
        }
    };
    let accept = tungstenite::handshake::derive_accept_key(key.as_bytes());
    let head = format!("HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Accept: {accept}\r\n\r\n");
    if s.write_all(head.as_bytes()).is_err() {
        return;
    }
    let _ = s.set_read_timeout(Some(Duration::from_millis(2)));
    let config = WebSocketConfig::default().max_message_size(Some(MAX_MESSAGE)).max_frame_size(Some(MAX_MESSAGE));
    let mut ws = WebSocket::from_raw_socket(s, Role::Server, Some(config));
    let mut session = Session { id: hub.next_session.fetch_add(1, Ordering::Relaxed), last_command: None };
    let _release = OwnerRelease { hub, session: session.id };
    let hello = json!({"type": "hello", "session": session.id, "source": if hub.replay.is_some() { "replay" } else { "live" }, "rate_hz": hub.cfg.rate_hz, "camera": hub.cfg.camera.is_some()});
    if ws.send(Message::text(hello.to_string())).is_ok() {
        session_loop(&mut ws, &mut session, hub);
    }
}

struct Session {
    id: u64,
    last_command: Option<Instant>,
}

fn session_loop(ws: &mut WebSocket<TcpStream>, session: &mut Session, hub: &Arc<Hub>) {
    let mut sent_generation = 0;
    loop {
        let body = {
            let f = lock(&hub.frame);
            let f = if f.generation == sent_generation { hub.tick.wait_timeout(f, Duration::from_millis(20)).map(|r| r.0).unwrap_or_else(|e| e.into_inner().0) } else { f };
            if f.generation == sent_generation {
                None
            } else {
                sent_generation = f.generation;
                Some(if f.owner == Some(session.id) { f.for_owner.clone() } else { f.for_viewer.clone() })
            }
        };
        if let Some(text) = body {
            if ws.send(Message::Text(text)).is_err() {
                return;
            }
        }
        loop {
            match ws.read() {
                Ok(Message::Text(t)) => {
                    let reply = handle_message(t.as_str(), session, hub);
                    if ws.send(Message::text(reply.to_string())).is_err() {
                        return;
                    }
                }
                Ok(Message::Binary(_)) => {
                    let reply = json!({"type": "reply", "ok": false, "message": "binary messages are not accepted: send JSON text"});
                    if ws.send(Message::text(reply.to_string())).is_err() {
                        return;
                    }
                }
                Ok(Message::Close(_)) => return,
                Ok(_) => {}
                Err(tungstenite::Error::Io(e)) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => break,
                Err(tungstenite::Error::Capacity(_)) => {
                    // an oversized message: this connection ends (1009), the server serves on
                    let _ = ws.close(Some(tungstenite::protocol::CloseFrame { code: tungstenite::protocol::frame::coding::CloseCode::Size, reason: "message too large".into() }));
                    let _ = ws.flush();
                    return;
                }
                Err(_) => return,
            }
        }
    }
}

fn refuse(message: impl Into<String>) -> Value {
    json!({"type": "reply", "ok": false, "message": message.into()})
}

/// Answers one message of a viewer.
fn handle_message(text: &str, session: &mut Session, hub: &Hub) -> Value {
    let Ok(msg) = serde_json::from_str::<Value>(text) else {
        return refuse("malformed message: not JSON");
    };
    let Some(kind) = msg.get("type").and_then(Value::as_str) else {
        return refuse("malformed message: no \"type\"");
    };
    let now = Instant::now();
    match kind {
        "claim" => {
            let mut owner = lock(&hub.owner);
            match *owner {
                Some(o) if o != session.id => refuse(format!("session {o} holds the controls; this page is read-only")),
                _ => {
                    *owner = Some(session.id);
                    json!({"type": "reply", "ok": true, "message": "you hold the controls"})
                }
            }
        }
        "release" => {
            let mut owner = lock(&hub.owner);
            if *owner == Some(session.id) {
                *owner = None;
            }
            json!({"type": "reply", "ok": true, "message": "controls released"})
        }
        "seek" | "play" | "pause" => {
            let Some(replay) = &hub.replay else {
                return refuse(format!("{kind}: only a replayed log has a time line"));
            };
            if session.last_command.is_some_and(|t| now.duration_since(t).as_secs_f64() < COMMAND_INTERVAL) {
                return refuse(format!("rate limited: at most one replay request per {COMMAND_INTERVAL} s"));
            }
            session.last_command = Some(now);
            let mut r = lock(replay);
            match kind {
                "play" => r.play(now),
                "pause" => r.pause(now),
                _ => match msg.get("t").and_then(Value::as_f64) {
                    Some(t) => {
                        if let Err(e) = r.seek(t, now) {
                            return refuse(e);
                        }
                    }
                    None => return refuse("seek needs a number \"t\" [Unix s]"),
                },
            }
            json!({"type": "reply", "ok": true, "message": kind})
        }
        "command" => command(&msg, session, hub, now),
        other => refuse(format!("unknown message type '{}'", other.chars().take(32).collect::<String>())),
    }
}

/// Checks a command here (owner, live and fresh stream, rate, shape) and forwards it.
fn command(msg: &Value, session: &mut Session, hub: &Hub, now: Instant) -> Value {
    if *lock(&hub.owner) != Some(session.id) {
        return refuse("not the owner: take the controls first");
    }
    let Some(out) = &hub.command_out else {
        return refuse("a replayed log has no controller to command");
    };
    if lock(&hub.latest).stale(now) {
        return refuse("stream stale: no command is sent");
    }
    if let Some(t) = session.last_command {
        if now.duration_since(t).as_secs_f64() < COMMAND_INTERVAL {
            return refuse(format!("rate limited: at most one command per {COMMAND_INTERVAL} s"));
        }
    }
    let value = msg.get("value");
    let (kind, v) = match msg.get("kind").and_then(Value::as_str) {
        Some("stiffness") => (OperatorCommand::KIND_STIFFNESS, value.and_then(Value::as_f64)),
        Some("force_scale") => (OperatorCommand::KIND_FORCE_SCALE, value.and_then(Value::as_f64)),
        Some("mode") => (OperatorCommand::KIND_MODE, value.and_then(Value::as_str).and_then(|m| OPERATOR_MODES.iter().position(|x| *x == m)).map(|i| i as f64)),
        Some("record") => (OperatorCommand::KIND_RECORD, value.and_then(Value::as_bool).map(|b| if b { 1.0 } else { 0.0 })),
        Some("stop") => (OperatorCommand::KIND_STOP, Some(0.0)),
        _ => return refuse("command needs \"kind\": stiffness, force_scale, mode, record or stop"),
    };
    let Some(v) = v else {
        return refuse("command value missing or of the wrong type (stiffness, force_scale: number; mode: teleoperation, autonomous, collaboration; record: true/false)");
    };
    let utime = teleskill_lcm::slots::utime_now();
    // sequence numbers grow across console restarts too (the controller refuses older ones)
    let mut cur = hub.seq.load(Ordering::Acquire);
    let seq = loop {
        let next = (cur + 1).max(utime);
        match hub.seq.compare_exchange(cur, next, Ordering::AcqRel, Ordering::Acquire) {
            Ok(_) => break next,
            Err(c) => cur = c,
        }
    };
    let cmd = OperatorCommand { utime, seq, kind, value: v, sender: format!("console session {}", session.id) };
    let mut buf = [0u8; 256];
    if let Err(e) = lock(out).publish_message(&hub.command_channel, &cmd, &mut buf) {
        return refuse(format!("not sent: {e}"));
    }
    session.last_command = Some(now);
    json!({"type": "reply", "ok": true, "message": format!("command #{seq} sent; the controller answers in its status"), "seq": seq})
}

/// Load test of a running console: `viewers` WebSocket clients on `url` (the URL the console
/// printed, `http://host:port/[?token=…]`) for `seconds` after a 1 s warm-up; returns each
/// viewer's snapshot rate [Hz]. Clients are plain threads with `tungstenite`, so on a small
/// machine the client side costs little next to the server it measures.
pub fn load_test(url: &str, viewers: usize, seconds: f64) -> Result<Vec<f64>, String> {
    if !((1..=1000).contains(&viewers) && seconds.is_finite() && (0.5..=3600.0).contains(&seconds)) {
        return Err(format!("load test: viewers {viewers} must be in 1..=1000, seconds {seconds} in [0.5, 3600]"));
    }
    let rest = url.strip_prefix("http://").ok_or_else(|| format!("load test: '{url}' is not an http:// URL"))?;
    let split = rest.find(['/', '?']).unwrap_or(rest.len());
    let (host, tail) = rest.split_at(split);
    let host = host.to_string();
    let query = tail.split_once('?').map(|(_, q)| format!("?{q}")).unwrap_or_default();
    let addr: SocketAddr = std::net::ToSocketAddrs::to_socket_addrs(&host).ok().and_then(|mut a| a.next()).ok_or_else(|| format!("load test: '{host}' is not host:port"))?;
    let ws_url = format!("ws://{host}/ws{query}");
    let start = Instant::now() + Duration::from_secs(1);
    let end = start + Duration::from_secs_f64(seconds);
    let mut threads = Vec::with_capacity(viewers);
    for _ in 0..viewers {
        let (host, ws_url) = (host.clone(), ws_url.clone());
        let viewer = std::thread::Builder::new().name("console-viewer".into()).spawn(move || -> Result<f64, String> {
                let stream = TcpStream::connect_timeout(&addr, Duration::from_secs(5)).map_err(|e| format!("{host}: {e}"))?;
                stream.set_read_timeout(Some(Duration::from_millis(500))).map_err(|e| e.to_string())?;
                let (mut ws, _) = tungstenite::client::client(ws_url.as_str(), stream).map_err(|e| format!("{ws_url}: {e}"))?;
                let mut n = 0u64;
                loop {
                    let now = Instant::now();
                    if now >= end {
                        break;
                    }
                    match ws.read() {
                        Ok(Message::Text(t)) if now >= start && t.as_str().starts_with("{\"you_own\"") => n += 1,
                        Ok(_) => {}
                        Err(tungstenite::Error::Io(e)) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
                        Err(e) => return Err(format!("viewer: {e}")),
                    }
                }
                let _ = ws.close(None);
                Ok(n as f64 / seconds)
            });
        threads.push(viewer.map_err(|e| format!("load test: viewer thread: {e}"))?);
    }
    threads.into_iter().map(|t| t.join().map_err(|_| "a viewer thread panicked".to_string())?).collect()
}
