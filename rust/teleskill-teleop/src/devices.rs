//! Real leader devices, loaded at run time (no link-time dependency on a proprietary SDK):
//!
//! - [`HdDevice`]: a Touch / Touch X through the OpenHaptics HD API of whatever `libHD` is
//!   given — 3D Systems' own, or the project's device simulator `libHD_teleskill_sim.so`
//!   (same entry points and enum values). A 1 kHz servo callback scheduled with
//!   `hdScheduleAsynchronous` reads position, velocity, transform and buttons inside
//!   `hdBeginFrame`/`hdEndFrame` (mm → m) and renders the commanded force, clamped to
//!   `HD_NOMINAL_MAX_FORCE`; device errors (`hdGetError`) are counted and kept as text.
//! - [`Spnav`]: a SpaceMouse through libspnav (spacenavd's client library): `spnav_open`,
//!   `spnav_poll_event`, `spnav_close`.
//!
//! A missing library or symbol is a clear error naming the library and what to install.

use libloading::Library;
use std::ffi::{c_char, c_int, c_uint, c_ulong, c_ushort, c_void};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

// OpenHaptics hdDefines.h values (checked against pip pyopenhaptics, see cpp/haptics).
const HD_CURRENT_BUTTONS: c_uint = 0x2000;
const HD_CURRENT_POSITION: c_uint = 0x2050;
const HD_CURRENT_VELOCITY: c_uint = 0x2051;
const HD_CURRENT_TRANSFORM: c_uint = 0x2052;
const HD_NOMINAL_MAX_FORCE: c_uint = 0x2603;
const HD_CURRENT_FORCE: c_uint = 0x2700;
const HD_FORCE_OUTPUT: c_uint = 0x4000;
const HD_CALLBACK_CONTINUE: c_uint = 1;
const HD_MAX_SCHEDULER_PRIORITY: c_ushort = 0xFFFF;
const HD_SUCCESS: c_uint = 0;

#[repr(C)]
#[derive(Clone, Copy)]
struct HdErrorInfo {
    error_code: c_uint,
    internal_error_code: c_int,
    hhd: c_uint,
}

type HdCallback = unsafe extern "C" fn(*mut c_void) -> c_uint;

struct HdApi {
    init_device: unsafe extern "C" fn(*const c_char) -> c_uint,
    disable_device: unsafe extern "C" fn(c_uint),
    enable: unsafe extern "C" fn(c_uint),
    start_scheduler: unsafe extern "C" fn(),
    stop_scheduler: unsafe extern "C" fn(),
    schedule_asynchronous: unsafe extern "C" fn(HdCallback, *mut c_void, c_ushort) -> c_ulong,
    unschedule: unsafe extern "C" fn(c_ulong),
    begin_frame: unsafe extern "C" fn(c_uint),
    end_frame: unsafe extern "C" fn(c_uint),
    get_doublev: unsafe extern "C" fn(c_uint, *mut f64),
    get_integerv: unsafe extern "C" fn(c_uint, *mut c_int),
    set_doublev: unsafe extern "C" fn(c_uint, *const f64),
    get_error: unsafe extern "C" fn() -> HdErrorInfo,
    // the teleskill simulator's scripting extensions (absent in the real SDK)
    sim_set_hand: Option<unsafe extern "C" fn(*const f64, *const f64, f64, f64)>,
    sim_set_buttons: Option<unsafe extern "C" fn(c_int)>,
}

/// The stylus state of the last servo tick (SI units, device base).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HdState {
    /// Stylus tip position [m] and velocity [m/s].
    pub position: [f64; 3],
    pub velocity: [f64; 3],
    /// 4×4 column-major transform, translation in m.
    pub transform: [f64; 16],
    /// HD_DEVICE_BUTTON_* bits.
    pub buttons: i32,
    /// Force rendered at that tick [N].
    pub force: [f64; 3],
    /// Servo ticks run, ticks whose force was clamped, device errors seen.
    pub ticks: u64,
    pub clamped: u64,
    pub errors: u64,
}

struct HdShared {
    api: HdApi,
    device: c_uint,
    max_force: f64,
    command: Mutex<[f64; 3]>,
    state: Mutex<(HdState, String)>,
    running: AtomicBool,
}

/// A haptic device through a run-time loaded `libHD`. Not `Clone`; dropping it stops the
/// servo loop and disables the device.
pub struct HdDevice {
    shared: Arc<HdShared>,
    servo: c_ulong,
    _lib: Library,
}

unsafe extern "C" fn hd_servo(user: *mut c_void) -> c_uint {
    // SAFETY: `user` is the Arc<HdShared> pointer kept alive by the HdDevice until unscheduled.
    let s = unsafe { &*(user as *const HdShared) };
    if !s.running.load(Ordering::Acquire) {
        return HD_CALLBACK_CONTINUE;
    }
    let (mut p, mut v, mut m) = ([0.0f64; 3], [0.0f64; 3], [0.0f64; 16]);
    let mut buttons: c_int = 0;
    // the command is read without blocking the servo thread: if the main loop holds the lock
    // this instant, the previous tick's force is rendered again
    let mut f = [0.0; 3];
    if let Ok(c) = s.command.try_lock() {
        f = *c;
    } else if let Ok(st) = s.state.try_lock() {
        f = st.0.force;
    }
    let n = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
    let clamp = n > s.max_force;
    if clamp {
        for x in f.iter_mut() {
            *x *= s.max_force / n;
        }
    }
    // SAFETY: valid symbols of the loaded library, buffers of the sizes the HD API writes.
    let err = unsafe {
        (s.api.begin_frame)(s.device);
        (s.api.get_doublev)(HD_CURRENT_POSITION, p.as_mut_ptr());
        (s.api.get_doublev)(HD_CURRENT_VELOCITY, v.as_mut_ptr());
        (s.api.get_doublev)(HD_CURRENT_TRANSFORM, m.as_mut_ptr());
        (s.api.get_integerv)(HD_CURRENT_BUTTONS, &mut buttons);
        (s.api.set_doublev)(HD_CURRENT_FORCE, f.as_ptr());
        (s.api.end_frame)(s.device);
        (s.api.get_error)()
    };
    if let Ok(mut st) = s.state.try_lock() {
        let (state, message) = &mut *st;
        for i in 0..3 {
            state.position[i] = p[i] * 1e-3;
            state.velocity[i] = v[i] * 1e-3;
        }
        m[12] *= 1e-3;
        m[13] *= 1e-3;
        m[14] *= 1e-3;
        state.transform = m;
        state.buttons = buttons;
        state.force = f;
        state.ticks += 1;
        state.clamped += clamp as u64;
        if err.error_code != HD_SUCCESS {
            state.errors += 1;
            if message.is_empty() {
                // first error only: formatting once is the slow path
                *message = format!("servo: HD error 0x{:04x} (internal {})", err.error_code, err.internal_error_code);
            }
        }
    }
    HD_CALLBACK_CONTINUE
}

/// The function pointer `name` of `lib`, typed by the caller (the C signature it documents).
fn sym<T: Copy>(lib: &Library, path: &str, name: &str) -> Result<T, String> {
    // SAFETY: T is the documented C signature of `name` (checked by the callers' types).
    let s: libloading::Symbol<'_, T> = unsafe { lib.get(name.as_bytes()) }.map_err(|e| format!("{path}: no symbol {name} ({e}); is this the right library?"))?;
    Ok(*s)
}

impl HdDevice {
    /// Loads `library` (a path, or a name the dynamic loader searches, e.g. `libHD.so`), opens
    /// the default device, enables force output, schedules the servo callback and starts the
    /// scheduler.
    pub fn open(library: &str) -> Result<HdDevice, String> {
        // SAFETY: loading a library runs its initialisers; the HD library is trusted like any driver.
        let lib = unsafe { Library::new(library) }.map_err(|e| {
            format!("cannot load the HD library '{library}' ({e}): install OpenHaptics (libHD.so), or pass the project's simulator libHD_teleskill_sim.so (built in cpp/haptics)")
        })?;
        let api = HdApi {
            init_device: sym(&lib, library, "hdInitDevice")?,
            disable_device: sym(&lib, library, "hdDisableDevice")?,
            enable: sym(&lib, library, "hdEnable")?,
            start_scheduler: sym(&lib, library, "hdStartScheduler")?,
            stop_scheduler: sym(&lib, library, "hdStopScheduler")?,
            schedule_asynchronous: sym(&lib, library, "hdScheduleAsynchronous")?,
            unschedule: sym(&lib, library, "hdUnschedule")?,
            begin_frame: sym(&lib, library, "hdBeginFrame")?,
            end_frame: sym(&lib, library, "hdEndFrame")?,
            get_doublev: sym(&lib, library, "hdGetDoublev")?,
            get_integerv: sym(&lib, library, "hdGetIntegerv")?,
            set_doublev: sym(&lib, library, "hdSetDoublev")?,
            get_error: sym(&lib, library, "hdGetError")?,
            // SAFETY: optional simulator extensions, signatures as in cpp/haptics/hd_teleskill_sim.h
            sim_set_hand: sym(&lib, library, "teleskill_hd_sim_set_hand").ok(),
            sim_set_buttons: sym(&lib, library, "teleskill_hd_sim_set_buttons").ok(),
        };
        // SAFETY: HD API calls in the documented order.
        unsafe {
            let device = (api.init_device)(std::ptr::null());
            let e = (api.get_error)();
            if e.error_code != HD_SUCCESS {
                return Err(format!("hdInitDevice: HD error 0x{:04x} (internal {}): no device, or the driver is not running", e.error_code, e.internal_error_code));
            }
            let mut max_force = 0.0;
            (api.get_doublev)(HD_NOMINAL_MAX_FORCE, &mut max_force);
            if !(max_force.is_finite() && max_force > 0.0) {
                (api.disable_device)(device);
                return Err(format!("HD_NOMINAL_MAX_FORCE reads {max_force} N"));
            }
            (api.enable)(HD_FORCE_OUTPUT);
            let shared = Arc::new(HdShared { api, device, max_force, command: Mutex::new([0.0; 3]), state: Mutex::new((HdState::default(), String::new())), running: AtomicBool::new(true) });
            let user = Arc::as_ptr(&shared) as *mut c_void;
            let servo = (shared.api.schedule_asynchronous)(hd_servo, user, HD_MAX_SCHEDULER_PRIORITY);
            (shared.api.start_scheduler)();
            let e = (shared.api.get_error)();
            if e.error_code != HD_SUCCESS {
                (shared.api.stop_scheduler)();
                (shared.api.unschedule)(servo);
                (shared.api.disable_device)(device);
                return Err(format!("starting the servo loop: HD error 0x{:04x}", e.error_code));
            }
            Ok(HdDevice { shared, servo, _lib: lib })
        }
    }

    /// `HD_NOMINAL_MAX_FORCE` [N].
    pub fn max_force(&self) -> f64 {
        self.shared.max_force
    }

    /// Commands a force [N, device base]; non-finite → zero. Rendered from the next servo tick.
    pub fn set_force(&self, f: &[f64; 3]) {
        let ok = f.iter().all(|v| v.is_finite());
        if let Ok(mut c) = self.shared.command.lock() {
            *c = if ok { *f } else { [0.0; 3] };
        }
    }

    /// The state of the last servo tick and the first device error's text (empty if none).
    pub fn read(&self) -> (HdState, String) {
        self.shared.state.lock().map(|s| s.clone()).unwrap_or_default()
    }

    /// True when the library is the teleskill device simulator (it exports the scripting calls).
    pub fn is_simulator(&self) -> bool {
        self.shared.api.sim_set_hand.is_some()
    }

    /// Simulator only: the scripted hand's target [m], velocity [m/s], stiffness and damping.
    pub fn sim_set_hand(&self, p: &[f64; 3], v: &[f64; 3], stiffness: f64, damping: f64) -> bool {
        match self.shared.api.sim_set_hand {
            // SAFETY: simulator extension with 3-double buffers.
            Some(f) => unsafe {
                f(p.as_ptr(), v.as_ptr(), stiffness, damping);
                true
            },
            None => false,
        }
    }

    /// Simulator only: the buttons the scripted hand holds.
    pub fn sim_set_buttons(&self, b: i32) -> bool {
        match self.shared.api.sim_set_buttons {
            // SAFETY: simulator extension.
            Some(f) => unsafe {
                f(b);
                true
            },
            None => false,
        }
    }
}

impl Drop for HdDevice {
    fn drop(&mut self) {
        self.set_force(&[0.0; 3]);
        self.shared.running.store(false, Ordering::Release);
        // SAFETY: teardown in the SDK's order; after hdStopScheduler the callback no longer runs,
        // so the Arc the callback borrows may go with self.
        unsafe {
            (self.shared.api.stop_scheduler)();
            (self.shared.api.unschedule)(self.servo);
            (self.shared.api.disable_device)(self.shared.device);
        }
    }
}

/// One libspnav event.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SpnavEvent {
    /// Axis counts x y z rx ry rz (libspnav's convention).
    Motion([i32; 6]),
    Button { number: i32, pressed: bool },
}

/// `spnav_event` (libspnav `spnav.h`): a union whose largest member is the motion event
/// (int type; int x, y, z, rx, ry, rz; unsigned period; int* data). Over-sized here.
#[repr(C, align(8))]
struct RawSpnavEvent([c_int; 16]);

const SPNAV_EVENT_MOTION: c_int = 1;
const SPNAV_EVENT_BUTTON: c_int = 2;

/// A SpaceMouse through a run-time loaded libspnav (connected to spacenavd).
pub struct Spnav {
    poll: unsafe extern "C" fn(*mut RawSpnavEvent) -> c_int,
    close: unsafe extern "C" fn() -> c_int,
    _lib: Library,
}

impl Spnav {
    /// Loads `library` (e.g. `libspnav.so.0`) and connects to spacenavd.
    pub fn open(library: &str) -> Result<Spnav, String> {
        // SAFETY: loading libspnav runs no code of concern.
        let lib = unsafe { Library::new(library) }.map_err(|e| format!("cannot load libspnav '{library}' ({e}): install it (Debian: libspnav0 / libspnav-dev) and run spacenavd"))?;
        let open: unsafe extern "C" fn() -> c_int = sym(&lib, library, "spnav_open")?;
        let poll = sym(&lib, library, "spnav_poll_event")?;
        let close = sym(&lib, library, "spnav_close")?;
        // SAFETY: libspnav's documented call.
        if unsafe { open() } == -1 {
            return Err("spnav_open failed: spacenavd is not running (or its socket is not reachable)".into());
        }
        Ok(Spnav { poll, close, _lib: lib })
    }

    /// The next pending event, if any (non-blocking). Other event types are skipped.
    pub fn poll(&mut self) -> Option<SpnavEvent> {
        loop {
            let mut ev = RawSpnavEvent([0; 16]);
            // SAFETY: the buffer is larger than spnav_event and 8-aligned.
            if unsafe { (self.poll)(&mut ev) } == 0 {
                return None;
            }
            let e = &ev.0;
            match e[0] {
                SPNAV_EVENT_MOTION => return Some(SpnavEvent::Motion([e[1], e[2], e[3], e[4], e[5], e[6]])),
                // struct spnav_event_button { int type; int press; int bnum; }
                SPNAV_EVENT_BUTTON => return Some(SpnavEvent::Button { number: e[2], pressed: e[1] != 0 }),
                _ => continue,
            }
        }
    }
}

impl Drop for Spnav {
    fn drop(&mut self) {
        // SAFETY: opened in `open`.
        unsafe {
            (self.close)();
        }
    }
}
