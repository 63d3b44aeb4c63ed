//! UDP multicast and log files through liblcm itself (bound by bindgen in [`crate::sys`]), so wire
//! behaviour (LC02 short messages, LC03 fragments, `udpm://` URLs, `LCM_DEFAULT_URL`) and the log format are
//! LCM's by construction.

use crate::codec::{DecodeError, LcmMessage};
use crate::sys;
use std::ffi::{c_char, c_void, CStr, CString};
use std::fmt;
use std::ptr::NonNull;

/// LCM's default URL when neither an URL nor `LCM_DEFAULT_URL` is given (lcm `udpm_util.h`).
pub const DEFAULT_URL: &str = "udpm://239.255.76.67:7667?ttl=0";

/// A transport or log error.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LcmError {
    /// `lcm_create` failed (for udpm: usually no multicast route; `teleskill lcm doctor` prints the fix).
    Create { url: String },
    /// A channel or URL contains a NUL byte.
    InvalidName(String),
    /// `lcm_publish` failed.
    Publish { channel: String },
    /// `lcm_subscribe` failed.
    Subscribe { channel: String },
    /// `lcm_handle_timeout` failed.
    Handle,
    /// A log file could not be opened or written.
    Log { path: String, reason: String },
    /// A message failed to decode.
    Decode(DecodeError),
}

impl fmt::Display for LcmError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LcmError::Create { url } => write!(
                f,
                "liblcm could not start on '{url}' (for udpm:// this usually means no multicast route; run `teleskill lcm doctor`)"
            ),
            LcmError::InvalidName(n) => write!(f, "'{}' contains a NUL byte", n.escape_debug()),
            LcmError::Publish { channel } => write!(f, "liblcm failed to publish on '{channel}'"),
            LcmError::Subscribe { channel } => write!(f, "liblcm failed to subscribe to '{channel}'"),
            LcmError::Handle => write!(f, "liblcm's lcm_handle_timeout failed"),
            LcmError::Log { path, reason } => write!(f, "log {path}: {reason}"),
            LcmError::Decode(e) => write!(f, "{e}"),
        }
    }
}
impl std::error::Error for LcmError {}

fn cstring(s: &str) -> Result<CString, LcmError> {
    CString::new(s).map_err(|_| LcmError::InvalidName(s.to_string()))
}

type Handler = Box<dyn FnMut(&str, &[u8], i64) + Send>;

/// A liblcm instance (`lcm_t`). `Send`: it may move to the thread that uses it; not `Sync`: one thread
/// at a time publishes and handles (liblcm's own rule for one `lcm_t` used from several threads is stricter
/// than teleskill needs).
pub struct Lcm {
    ptr: NonNull<sys::lcm_t>,
    url: String,
    handlers: Vec<*mut Handler>,
}

unsafe impl Send for Lcm {}

extern "C" fn trampoline(rbuf: *const sys::lcm_recv_buf_t, channel: *const c_char, user: *mut c_void) {
    // SAFETY: liblcm passes back the user pointer given to lcm_subscribe (a live Box<Handler> owned by the
    // Lcm) and a valid receive buffer and channel for the duration of the call.
    let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| unsafe {
        let handler = &mut *(user as *mut Handler);
        let rbuf = &*rbuf;
        let data = if rbuf.data.is_null() || rbuf.data_size == 0 {
            &[][..]
        } else {
            std::slice::from_raw_parts(rbuf.data as *const u8, rbuf.data_size as usize)
        };
        let channel = CStr::from_ptr(channel).to_string_lossy();
        handler(&channel, data, rbuf.recv_utime);
    }));
}

impl Lcm {
    /// Starts liblcm on `url` (`udpm://group:port?ttl=N`, `file:///path?mode=r|w`, …); `None` uses
    /// `LCM_DEFAULT_URL` when set, else [`DEFAULT_URL`] (liblcm's own rule).
    pub fn new(url: Option<&str>) -> Result<Lcm, LcmError> {
        let shown = match url {
            Some(u) => u.to_string(),
            None => std::env::var("LCM_DEFAULT_URL").unwrap_or_else(|_| DEFAULT_URL.to_string()),
        };
        let c = url.map(cstring).transpose()?;
        // SAFETY: a NUL-terminated string or NULL, as lcm_create accepts.
        let ptr = unsafe { sys::lcm_create(c.as_ref().map_or(std::ptr::null(), |c| c.as_ptr())) };
        NonNull::new(ptr).map(|ptr| Lcm { ptr, url: shown, handlers: Vec::new() }).ok_or(LcmError::Create { url: url.map_or(shown_default(), str::to_string) })
    }

    /// The URL this instance was started on.
    pub fn url(&self) -> &str {
        &self.url
    }

    /// Publishes raw bytes on `channel`.
    pub fn publish(&self, channel: &CStr, data: &[u8]) -> Result<(), LcmError> {
        // SAFETY: valid lcm_t, NUL-terminated channel, data valid for data.len() bytes.
        let rc = unsafe { sys::lcm_publish(self.ptr.as_ptr(), channel.as_ptr(), data.as_ptr() as *const c_void, data.len() as _) };
        if rc != 0 {
            return Err(LcmError::Publish { channel: channel.to_string_lossy().into_owned() });
        }
        Ok(())
    }

    /// Encodes `msg` into `buf` (no allocation) and publishes it.
    pub fn publish_message<T: LcmMessage>(&self, channel: &CStr, msg: &T, buf: &mut [u8]) -> Result<(), LcmError> {
        let n = msg.encode(buf).map_err(|e| LcmError::Publish { channel: format!("{} ({e})", channel.to_string_lossy()) })?;
        self.publish(channel, &buf[..n])
    }

    /// Calls `handler(channel, data, receive_time_us)` for every message whose channel matches the
    /// regular expression `channel` (LCM's rule), from inside [`Lcm::handle_timeout`].
    pub fn subscribe<F: FnMut(&str, &[u8], i64) + Send + 'static>(&mut self, channel: &str, handler: F) -> Result<(), LcmError> {
        let c = cstring(channel)?;
        let boxed: *mut Handler = Box::into_raw(Box::new(Box::new(handler) as Handler));
        // SAFETY: valid lcm_t; the trampoline matches lcm_msg_handler_t; `boxed` lives until Drop.
        let sub = unsafe { sys::lcm_subscribe(self.ptr.as_ptr(), c.as_ptr(), Some(trampoline), boxed as *mut c_void) };
        if sub.is_null() {
            // SAFETY: not registered, so still exclusively ours
            drop(unsafe { Box::from_raw(boxed) });
            return Err(LcmError::Subscribe { channel: channel.to_string() });
        }
        self.handlers.push(boxed);
        Ok(())
    }

    /// Subscribes with decoding: `handler` gets each message of type `T` or the decode error.
    pub fn subscribe_message<T: LcmMessage + 'static, F>(&mut self, channel: &str, mut handler: F) -> Result<(), LcmError>
    where
        F: FnMut(&str, Result<T, DecodeError>, i64) + Send + 'static,
    {
        self.subscribe(channel, move |ch, data, t| handler(ch, T::decode(data), t))
    }

    /// Waits up to `timeout_ms` for one message and dispatches it; `Ok(true)` when one was handled.
    pub fn handle_timeout(&mut self, timeout_ms: i32) -> Result<bool, LcmError> {
        // SAFETY: valid lcm_t.
        match unsafe { sys::lcm_handle_timeout(self.ptr.as_ptr(), timeout_ms) } {
            rc if rc > 0 => Ok(true),
            0 => Ok(false),
            _ => Err(LcmError::Handle),
        }
    }
}

fn shown_default() -> String {
    std::env::var("LCM_DEFAULT_URL").unwrap_or_else(|_| DEFAULT_URL.to_string())
}

impl Drop for Lcm {
    fn drop(&mut self) {
        // SAFETY: lcm_destroy frees the subscriptions; no handler runs after it, so the boxes can go.
        unsafe {
            sys::lcm_destroy(self.ptr.as_ptr());
            for h in self.handlers.drain(..) {
                drop(Box::from_raw(h));
            }
        }
    }
}

/// One event of an LCM log file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogEvent {
    /// Event number as stored in the log.
    pub event_number: i64,
    /// Time the event was recorded [µs since the Unix epoch].
    pub timestamp: i64,
    pub channel: String,
    pub data: Vec<u8>,
}

/// An LCM log file opened through liblcm's eventlog (`lcm_eventlog_*`). `Send`, not `Sync`.
pub struct Log {
    ptr: NonNull<sys::lcm_eventlog_t>,
    path: String,
    next_event: i64,
}

unsafe impl Send for Log {}

impl Log {
    fn open(path: &str, mode: &str) -> Result<Log, LcmError> {
        let p = cstring(path)?;
        let m = cstring(mode)?;
        // SAFETY: NUL-terminated strings.
        let ptr = unsafe { sys::lcm_eventlog_create(p.as_ptr(), m.as_ptr()) };
        NonNull::new(ptr).map(|ptr| Log { ptr, path: path.to_string(), next_event: 0 }).ok_or_else(|| LcmError::Log {
            path: path.to_string(),
            reason: format!("cannot open for {}", if mode == "r" { "reading" } else { "writing" }),
        })
    }
    /// Opens a log for reading.
    pub fn open_read(path: &str) -> Result<Log, LcmError> {
        Log::open(path, "r")
    }
    /// Creates (truncates) a log for writing.
    pub fn create(path: &str) -> Result<Log, LcmError> {
        Log::open(path, "w")
    }

    /// Appends one event (event numbers count from 0).
    pub fn write(&mut self, channel: &str, timestamp_us: i64, data: &[u8]) -> Result<(), LcmError> {
        let mut ev = sys::lcm_eventlog_event_t {
            eventnum: self.next_event,
            timestamp: timestamp_us,
            channellen: channel.len() as i32,
            datalen: data.len() as i32,
            channel: channel.as_ptr() as *mut c_char,
            data: data.as_ptr() as *mut c_void,
        };
        // SAFETY: valid log; the event's pointers are valid for their lengths during the call (liblcm only reads them).
        let rc = unsafe { sys::lcm_eventlog_write_event(self.ptr.as_ptr(), &mut ev) };
        if rc != 0 {
            return Err(LcmError::Log { path: self.path.clone(), reason: "write failed".into() });
        }
        self.next_event += 1;
        Ok(())
    }

    /// The next event, or `None` at the end of the log (or at a corrupt tail, which liblcm stops at).
    pub fn read_next(&mut self) -> Option<LogEvent> {
        // SAFETY: valid log; the event is copied then freed with liblcm's free.
        unsafe {
            let ev = sys::lcm_eventlog_read_next_event(self.ptr.as_ptr());
            if ev.is_null() {
                return None;
            }
            let e = &*ev;
            let channel = if e.channel.is_null() || e.channellen <= 0 {
                String::new()
            } else {
                String::from_utf8_lossy(std::slice::from_raw_parts(e.channel as *const u8, e.channellen as usize)).into_owned()
            };
            let data = if e.data.is_null() || e.datalen <= 0 {
                Vec::new()
            } else {
                std::slice::from_raw_parts(e.data as *const u8, e.datalen as usize).to_vec()
            };
            let out = LogEvent { event_number: e.eventnum, timestamp: e.timestamp, channel, data };
            sys::lcm_eventlog_free_event(ev);
            Some(out)
        }
    }
}

impl Iterator for Log {
    type Item = LogEvent;
    fn next(&mut self) -> Option<LogEvent> {
        self.read_next()
    }
}

impl Drop for Log {
    fn drop(&mut self) {
        // SAFETY: created by lcm_eventlog_create, destroyed once.
        unsafe { sys::lcm_eventlog_destroy(self.ptr.as_ptr()) }
    }
}
