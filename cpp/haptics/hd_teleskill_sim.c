/* teleskill HD device SIMULATOR — not the OpenHaptics SDK and not a device driver.
 *
 * A shared library (libHD_teleskill_sim.so) exporting the C entry points and enum values of
 * the OpenHaptics HD API that a Touch / Touch X servo loop uses, so CI can run haptic code
 * without the proprietary SDK or a device. Behind them: a 3-axis stylus (point mass with
 * viscous damping) driven at 1 kHz by the rendered force (clamped to the motor limit,
 * HD_NOMINAL_MAX_FORCE = 3.3 N) and by a scripted operator hand, a spring–damper to a hand
 * position the hand therefore feels the rendered force through. Units at the API are the
 * SDK's: mm, mm/s, N; HD_CURRENT_TRANSFORM is column-major with the translation in mm.
 *
 * Scripting (teleskill_hd_sim_* extensions, not part of the HD API): the hand target and
 * buttons can be set, and the stylus state read in SI units, by a test.
 *
 * Threading as in the SDK: hdStartScheduler runs a servo thread calling the scheduled
 * callbacks once per tick between an implicit state snapshot and force commit; the
 * hd* calls made inside a callback act on the frame (hdBeginFrame / hdEndFrame).
 */
#define _GNU_SOURCE
#include <math.h>
#include <pthread.h>
#include <stdint.h>
#include <string.h>
#include <time.h>

#include "hd_teleskill_sim.h"

#define SIM_MAX_CALLBACKS 32
#define SIM_RATE_HZ 1000
#define SIM_MAX_FORCE 3.3
#define SIM_MAX_CONTINUOUS_FORCE 0.88

typedef struct {
  double p[3], v[3]; /* m, m/s */
  int buttons;
} sim_state;

static struct {
  pthread_mutex_t lock;
  pthread_t thread;
  int initialized, running, in_frame, force_enabled, clamp_enabled;
  sim_state now, last;          /* the frame's snapshot and the previous tick's */
  double pending_force[3];      /* set inside a frame, committed by hdEndFrame [N] */
  double force[3];              /* what the motors apply [N] */
  double last_force[3];
  /* plant and scripted hand */
  double mass, damping, hand_k, hand_d, hand[3], hand_v[3];
  int hand_buttons;
  unsigned long ticks, clamped;
  HDSchedulerCallback cb[SIM_MAX_CALLBACKS];
  void* cb_data[SIM_MAX_CALLBACKS];
  HDErrorInfo error;
} g = {.lock = PTHREAD_MUTEX_INITIALIZER};

static void set_error(HDerror e) {
  if (g.error.errorCode == HD_SUCCESS) { /* the SDK keeps a stack; the first error is kept here */
    g.error.errorCode = e;
    g.error.internalErrorCode = 0;
    g.error.hHD = 0;
  }
}

static void clamp_force(const double in[3], double out[3]) {
  double n = sqrt(in[0] * in[0] + in[1] * in[1] + in[2] * in[2]);
  double s = 1.0;
  if (!(n == n) || isinf(n)) { out[0] = out[1] = out[2] = 0.0; set_error(HD_INVALID_VALUE); return; }
  if (n > SIM_MAX_FORCE) {
    if (g.clamp_enabled) { s = SIM_MAX_FORCE / n; g.clamped++; }
    else { s = 0.0; set_error(HD_EXCEEDED_MAX_FORCE); } /* the SDK's safety behaviour without clamping */
  }
  for (int i = 0; i < 3; i++) out[i] = in[i] * s;
}

/* one 1 ms step of the stylus: m·a = f_motor + k_h(hand − p) + d_h(ẏ_hand − v) − c·v */
static void plant_step(double dt) {
  g.last = g.now;
  memcpy(g.last_force, g.force, sizeof g.force);
  for (int i = 0; i < 3; i++) {
    double f_motor = g.force_enabled ? g.force[i] : 0.0;
    double f = f_motor + g.hand_k * (g.hand[i] - g.now.p[i]) + g.hand_d * (g.hand_v[i] - g.now.v[i]) - g.damping * g.now.v[i];
    g.now.v[i] += f / g.mass * dt;
    g.now.p[i] += g.now.v[i] * dt;
  }
  g.now.buttons = g.hand_buttons;
  g.ticks++;
}

static void run_callbacks(void) {
  for (int i = 0; i < SIM_MAX_CALLBACKS; i++) {
    HDSchedulerCallback cb = g.cb[i];
    if (!cb) continue;
    void* data = g.cb_data[i];
    pthread_mutex_unlock(&g.lock); /* callbacks call back into hd*() */
    HDCallbackCode rc = cb(data);
    pthread_mutex_lock(&g.lock);
    if (rc == HD_CALLBACK_DONE && g.cb[i] == cb) g.cb[i] = NULL;
  }
}

static void* servo(void* arg) {
  (void)arg;
  struct timespec next;
  clock_gettime(CLOCK_MONOTONIC, &next);
  pthread_mutex_lock(&g.lock);
  while (g.running) {
    plant_step(1.0 / SIM_RATE_HZ);
    run_callbacks();
    if (g.in_frame) { /* a callback that failed mid-frame: the tick closes the frame */
      g.in_frame = 0;
      clamp_force(g.pending_force, g.force);
    }
    pthread_mutex_unlock(&g.lock);
    next.tv_nsec += 1000000000L / SIM_RATE_HZ;
    if (next.tv_nsec >= 1000000000L) { next.tv_nsec -= 1000000000L; next.tv_sec++; }
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL);
    pthread_mutex_lock(&g.lock);
  }
  pthread_mutex_unlock(&g.lock);
  return NULL;
}

/* ---- HD API ---------------------------------------------------------------------------- */

HHD hdInitDevice(HDstring name) {
  (void)name;
  pthread_mutex_lock(&g.lock);
  HHD h = 0;
  if (g.initialized) { set_error(HD_DEVICE_ALREADY_INITIATED); h = HD_INVALID_HANDLE; }
  else {
    g.initialized = 1;
    memset(&g.now, 0, sizeof g.now);
    g.last = g.now;
    g.mass = 0.08; g.damping = 0.5; g.hand_k = 300.0; g.hand_d = 7.0;
    memset(g.hand, 0, sizeof g.hand); memset(g.hand_v, 0, sizeof g.hand_v);
    memset(g.force, 0, sizeof g.force); memset(g.pending_force, 0, sizeof g.pending_force);
    g.force_enabled = 0; g.clamp_enabled = 1; g.ticks = 0; g.clamped = 0;
  }
  pthread_mutex_unlock(&g.lock);
  return h;
}

static int bad_handle(HHD h) {
  if (!g.initialized || h != 0) { set_error(HD_BAD_HANDLE); return 1; }
  return 0;
}

HHD hdGetCurrentDevice(void) { return g.initialized ? 0 : HD_INVALID_HANDLE; }

void hdMakeCurrentDevice(HHD h) { pthread_mutex_lock(&g.lock); bad_handle(h); pthread_mutex_unlock(&g.lock); }

void hdDisableDevice(HHD h) {
  pthread_mutex_lock(&g.lock);
  if (!bad_handle(h)) { g.initialized = 0; g.force_enabled = 0; memset(g.force, 0, sizeof g.force); }
  pthread_mutex_unlock(&g.lock);
}

void hdEnable(HDenum cap) {
  pthread_mutex_lock(&g.lock);
  if (cap == HD_FORCE_OUTPUT) g.force_enabled = 1;
  else if (cap == HD_MAX_FORCE_CLAMPING) g.clamp_enabled = 1;
  else set_error(HD_INVALID_ENUM);
  pthread_mutex_unlock(&g.lock);
}

void hdDisable(HDenum cap) {
  pthread_mutex_lock(&g.lock);
  if (cap == HD_FORCE_OUTPUT) { g.force_enabled = 0; memset(g.force, 0, sizeof g.force); }
  else if (cap == HD_MAX_FORCE_CLAMPING) g.clamp_enabled = 0;
  else set_error(HD_INVALID_ENUM);
  pthread_mutex_unlock(&g.lock);
}

HDboolean hdIsEnabled(HDenum cap) {
  return cap == HD_FORCE_OUTPUT ? (HDboolean)g.force_enabled : cap == HD_MAX_FORCE_CLAMPING ? (HDboolean)g.clamp_enabled : 0;
}

void hdStartScheduler(void) {
  pthread_mutex_lock(&g.lock);
  if (!g.running) {
    g.running = 1;
    if (pthread_create(&g.thread, NULL, servo, NULL) != 0) { g.running = 0; set_error(HD_INVALID_OPERATION); }
  }
  pthread_mutex_unlock(&g.lock);
}

void hdStopScheduler(void) {
  pthread_mutex_lock(&g.lock);
  int was = g.running;
  g.running = 0;
  pthread_mutex_unlock(&g.lock);
  if (was) pthread_join(g.thread, NULL);
}

HDSchedulerHandle hdScheduleAsynchronous(HDSchedulerCallback cb, void* data, HDushort priority) {
  (void)priority;
  pthread_mutex_lock(&g.lock);
  HDSchedulerHandle h = 0;
  if (!cb) set_error(HD_INVALID_VALUE);
  else {
    for (int i = 0; i < SIM_MAX_CALLBACKS; i++)
      if (!g.cb[i]) { g.cb[i] = cb; g.cb_data[i] = data; h = (HDSchedulerHandle)(i + 1); break; }
    if (!h) set_error(HD_SCHEDULER_FULL);
  }
  pthread_mutex_unlock(&g.lock);
  return h;
}

/* Runs `cb` once in the caller's thread, serialised with the servo tick (a synchronous
 * call's usual use: copying state out of the servo loop). */
void hdScheduleSynchronous(HDSchedulerCallback cb, void* data, HDushort priority) {
  (void)priority;
  if (!cb) { pthread_mutex_lock(&g.lock); set_error(HD_INVALID_VALUE); pthread_mutex_unlock(&g.lock); return; }
  while (cb(data) == HD_CALLBACK_CONTINUE) {
  }
}

void hdUnschedule(HDSchedulerHandle h) {
  pthread_mutex_lock(&g.lock);
  if (h >= 1 && h <= SIM_MAX_CALLBACKS) g.cb[h - 1] = NULL;
  else set_error(HD_INVALID_VALUE);
  pthread_mutex_unlock(&g.lock);
}

void hdBeginFrame(HHD h) {
  pthread_mutex_lock(&g.lock);
  if (!bad_handle(h)) {
    if (g.in_frame) set_error(HD_ILLEGAL_BEGIN);
    g.in_frame = 1;
    memcpy(g.pending_force, g.force, sizeof g.force);
  }
  pthread_mutex_unlock(&g.lock);
}

void hdEndFrame(HHD h) {
  pthread_mutex_lock(&g.lock);
  if (!bad_handle(h)) {
    if (!g.in_frame) set_error(HD_ILLEGAL_END);
    g.in_frame = 0;
    clamp_force(g.pending_force, g.force);
  }
  pthread_mutex_unlock(&g.lock);
}

static void transform_of(const sim_state* s, double m[16]) {
  memset(m, 0, 16 * sizeof(double));
  m[0] = m[5] = m[10] = m[15] = 1.0; /* the simulated gimbal stays level */
  for (int i = 0; i < 3; i++) m[12 + i] = s->p[i] * 1e3;
}

void hdGetDoublev(HDenum what, HDdouble* out) {
  pthread_mutex_lock(&g.lock);
  if (!out) { set_error(HD_INVALID_VALUE); pthread_mutex_unlock(&g.lock); return; }
  switch (what) {
    case HD_CURRENT_POSITION: for (int i = 0; i < 3; i++) out[i] = g.now.p[i] * 1e3; break;
    case HD_LAST_POSITION: for (int i = 0; i < 3; i++) out[i] = g.last.p[i] * 1e3; break;
    case HD_CURRENT_VELOCITY: for (int i = 0; i < 3; i++) out[i] = g.now.v[i] * 1e3; break;
    case HD_LAST_VELOCITY: for (int i = 0; i < 3; i++) out[i] = g.last.v[i] * 1e3; break;
    case HD_CURRENT_TRANSFORM: transform_of(&g.now, out); break;
    case HD_LAST_TRANSFORM: transform_of(&g.last, out); break;
    case HD_CURRENT_FORCE: for (int i = 0; i < 3; i++) out[i] = g.in_frame ? g.pending_force[i] : g.force[i]; break;
    case HD_LAST_FORCE: for (int i = 0; i < 3; i++) out[i] = g.last_force[i]; break;
    case HD_NOMINAL_MAX_FORCE: out[0] = SIM_MAX_FORCE; break;
    case HD_NOMINAL_MAX_CONTINUOUS_FORCE: out[0] = SIM_MAX_CONTINUOUS_FORCE; break;
    case HD_UPDATE_RATE: out[0] = SIM_RATE_HZ; break;
    default: set_error(HD_INVALID_ENUM);
  }
  pthread_mutex_unlock(&g.lock);
}

void hdGetIntegerv(HDenum what, HDint* out) {
  pthread_mutex_lock(&g.lock);
  if (!out) set_error(HD_INVALID_VALUE);
  else if (what == HD_CURRENT_BUTTONS) out[0] = g.now.buttons;
  else if (what == HD_LAST_BUTTONS) out[0] = g.last.buttons;
  else if (what == HD_UPDATE_RATE) out[0] = SIM_RATE_HZ;
  else if (what == HD_INPUT_DOF) out[0] = 6;
  else if (what == HD_OUTPUT_DOF) out[0] = 3;
  else set_error(HD_INVALID_ENUM);
  pthread_mutex_unlock(&g.lock);
}

void hdSetDoublev(HDenum what, const HDdouble* in) {
  pthread_mutex_lock(&g.lock);
  if (!in) set_error(HD_INVALID_VALUE);
  else if (what != HD_CURRENT_FORCE) set_error(HD_INVALID_ENUM);
  else if (!g.in_frame) set_error(HD_INVALID_OPERATION); /* forces are set inside a frame */
  else memcpy(g.pending_force, in, 3 * sizeof(double));
  pthread_mutex_unlock(&g.lock);
}

HDstring hdGetString(HDenum what) {
  switch (what) {
    case HD_DEVICE_MODEL_TYPE: return "Touch (teleskill HD simulator)";
    case HD_DEVICE_VENDOR: return "teleskill simulator, not 3D Systems";
    case HD_DEVICE_SERIAL_NUMBER: return "SIM-0000";
    default: return "";
  }
}

HDErrorInfo hdGetError(void) {
  pthread_mutex_lock(&g.lock);
  HDErrorInfo e = g.error;
  g.error.errorCode = HD_SUCCESS;
  pthread_mutex_unlock(&g.lock);
  return e;
}

/* ---- scripting extensions (simulator only) --------------------------------------------- */

/* Hand target position [m] and velocity [m/s], device base; the hand pulls the stylus with
 * `stiffness` [N/m] and `damping` [N·s/m] (defaults 300 and 7). */
void teleskill_hd_sim_set_hand(const double position[3], const double velocity[3], double stiffness, double damping) {
  pthread_mutex_lock(&g.lock);
  for (int i = 0; i < 3; i++) { g.hand[i] = position[i]; g.hand_v[i] = velocity ? velocity[i] : 0.0; }
  if (stiffness >= 0 && stiffness == stiffness) g.hand_k = stiffness;
  if (damping >= 0 && damping == damping) g.hand_d = damping;
  pthread_mutex_unlock(&g.lock);
}

void teleskill_hd_sim_set_buttons(int buttons) { pthread_mutex_lock(&g.lock); g.hand_buttons = buttons; pthread_mutex_unlock(&g.lock); }

/* Stylus position [m], velocity [m/s], motor force [N]; servo ticks run; forces clamped. */
void teleskill_hd_sim_state(double position[3], double velocity[3], double force[3], unsigned long* ticks, unsigned long* clamped) {
  pthread_mutex_lock(&g.lock);
  for (int i = 0; i < 3; i++) { position[i] = g.now.p[i]; velocity[i] = g.now.v[i]; force[i] = g.force_enabled ? g.force[i] : 0.0; }
  *ticks = g.ticks;
  *clamped = g.clamped;
  pthread_mutex_unlock(&g.lock);
}

/* Stylus mass [kg] and viscous damping [N·s/m] (defaults 0.08 and 0.5). */
void teleskill_hd_sim_set_plant(double mass, double damping) {
  pthread_mutex_lock(&g.lock);
  if (mass > 0) g.mass = mass;
  if (damping >= 0) g.damping = damping;
  pthread_mutex_unlock(&g.lock);
}
