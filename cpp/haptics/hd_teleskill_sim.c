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
 * hd* calls made inside a callback act on the frame (hdBeginFrame / hdEndFrame), and
 * hdScheduleSynchronous runs its callback on the servo thread too (the caller waits).
 *
 * The servo loop takes no lock (C11 atomics only; no mutex anywhere in this file): the device
 * state and the frame belong to the servo thread; what other threads set (the scripted hand,
 * the plant) reaches it through a seqlock it reads without waiting (a torn read is retried
 * a few times, else the previous tick's values are kept); what other threads read (the state
 * outside a callback, teleskill_hd_sim_state) is a seqlock snapshot the servo thread
 * publishes each tick; callbacks sit in a table of atomic slots; errors are one atomic word.
 * A seqlock's data words are atomics themselves (relaxed), so no access is a data race in
 * the C11 memory model (Boehm, "Can seqlocks get along with programming language memory
 * models?", MSPC 2012, the fence-based reader).
 */
#define _GNU_SOURCE
#include <math.h>
#include <pthread.h>
#include <sched.h>
#include <stdatomic.h>
#include <stdint.h>
#include <string.h>
#include <time.h>

#include "hd_teleskill_sim.h"

#define SIM_MAX_CALLBACKS 32
#define SIM_RATE_HZ 1000
#define SIM_MAX_FORCE 3.3
#define SIM_MAX_CONTINUOUS_FORCE 0.88
#define SEQ_READ_TRIES 8

/* ---- seqlock: one sequence word guarding a fixed array of atomic doubles ----------------- */

#define SNAPSHOT_WORDS 20 /* p[3] v[3] buttons, last p[3] v[3] buttons, force[3], last_force[3] */

typedef struct {
  atomic_uint seq;
  _Atomic double w[SNAPSHOT_WORDS];
} seqlock;

/* Any number of writers (they exclude each other by CAS on the sequence; only non-servo
 * threads write the input, only the servo thread writes the snapshot). */
static void seq_write(seqlock* l, const double* v, int n) {
  unsigned s = atomic_load_explicit(&l->seq, memory_order_relaxed);
  for (;;) {
    if (!(s & 1u) && atomic_compare_exchange_weak_explicit(&l->seq, &s, s + 1u, memory_order_relaxed, memory_order_relaxed)) break;
    s = atomic_load_explicit(&l->seq, memory_order_relaxed);
  }
  atomic_thread_fence(memory_order_release);
  for (int i = 0; i < n; i++) atomic_store_explicit(&l->w[i], v[i], memory_order_relaxed);
  atomic_store_explicit(&l->seq, s + 2u, memory_order_release);
}

/* Returns 1 with a consistent copy in v, or 0 (v partly overwritten: callers read into a
 * scratch buffer) after SEQ_READ_TRIES torn attempts. Never waits. */
static int seq_read(seqlock* l, double* v, int n) {
  for (int t = 0; t < SEQ_READ_TRIES; t++) {
    unsigned s1 = atomic_load_explicit(&l->seq, memory_order_acquire);
    if (s1 & 1u) continue;
    for (int i = 0; i < n; i++) v[i] = atomic_load_explicit(&l->w[i], memory_order_relaxed);
    atomic_thread_fence(memory_order_acquire);
    if (atomic_load_explicit(&l->seq, memory_order_relaxed) == s1) return 1;
  }
  return 0;
}

/* ---- state ------------------------------------------------------------------------------- */

typedef struct {
  double p[3], v[3]; /* m, m/s */
  int buttons;
} sim_state;

/* input words: 0 mass, 1 damping, 2 hand_k, 3 hand_d, 4..6 hand, 7..9 hand_v, 10 buttons */
enum { IN_MASS = 0, IN_DAMPING, IN_HAND_K, IN_HAND_D, IN_HAND, IN_HAND_V = IN_HAND + 3, IN_BUTTONS = IN_HAND_V + 3, IN_WORDS };

/* owned by the servo thread (or by the caller while the scheduler is stopped) */
static struct {
  sim_state now, last;
  double force[3], last_force[3]; /* what the motors apply [N] */
  double in[IN_WORDS];            /* the last consistent input */
} servo_owned;

static struct {
  pthread_t thread;
  atomic_int initialized, running, force_enabled, clamp_enabled;
  atomic_int thread_active;      /* the servo thread exists and may touch servo_owned */
  atomic_ulong ticks, clamped;
  atomic_uint error;             /* first error since the last hdGetError, 0 = none */
  seqlock input;                 /* other threads → servo */
  seqlock snapshot;              /* servo → other threads */
  /* callback slots: state 0 free, 1 being filled, 2 scheduled */
  atomic_int slot_state[SIM_MAX_CALLBACKS];
  _Atomic(HDSchedulerCallback) slot_cb[SIM_MAX_CALLBACKS];
  _Atomic(void*) slot_data[SIM_MAX_CALLBACKS];
  atomic_int in_tick;            /* the servo thread is running callbacks */
  _Atomic(void*) sync_request;   /* one pending hdScheduleSynchronous */
} g;

typedef struct {
  HDSchedulerCallback cb;
  void* data;
  atomic_int done;
} sync_req;

/* per thread: is this the servo thread; the frame of this thread's callback */
static _Thread_local int on_servo_thread;
static _Thread_local int in_frame;
static _Thread_local double pending_force[3];

/* true while the servo thread may touch servo_owned (cleared by it, release, as it ends) */
static int servo_active(void) { return atomic_load_explicit(&g.thread_active, memory_order_acquire); }

static void set_error(HDerror e) {
  unsigned none = HD_SUCCESS; /* the SDK keeps a stack; the first error is kept here */
  atomic_compare_exchange_strong(&g.error, &none, (unsigned)e);
}

static void clamp_force(const double in[3], double out[3]) {
  double n = sqrt(in[0] * in[0] + in[1] * in[1] + in[2] * in[2]);
  double s = 1.0;
  if (!(n == n) || isinf(n)) { out[0] = out[1] = out[2] = 0.0; set_error(HD_INVALID_VALUE); return; }
  if (n > SIM_MAX_FORCE) {
    if (atomic_load(&g.clamp_enabled)) { s = SIM_MAX_FORCE / n; atomic_fetch_add_explicit(&g.clamped, 1, memory_order_relaxed); }
    else { s = 0.0; set_error(HD_EXCEEDED_MAX_FORCE); } /* the SDK's safety behaviour without clamping */
  }
  for (int i = 0; i < 3; i++) out[i] = in[i] * s;
}

static void publish_snapshot(void) {
  const sim_state* a = &servo_owned.now;
  const sim_state* b = &servo_owned.last;
  double w[SNAPSHOT_WORDS];
  for (int i = 0; i < 3; i++) {
    w[i] = a->p[i]; w[3 + i] = a->v[i];
    w[7 + i] = b->p[i]; w[10 + i] = b->v[i];
    w[14 + i] = servo_owned.force[i]; w[17 + i] = servo_owned.last_force[i];
  }
  w[6] = a->buttons;
  w[13] = b->buttons;
  seq_write(&g.snapshot, w, SNAPSHOT_WORDS);
}

/* state as seen by a thread other than the servo thread (the last published tick) */
static void read_snapshot(sim_state* now, sim_state* last, double force[3], double last_force[3]) {
  double w[SNAPSHOT_WORDS];
  while (!seq_read(&g.snapshot, w, SNAPSHOT_WORDS)) sched_yield(); /* not the servo thread: it may wait for the writer */
  for (int i = 0; i < 3; i++) {
    now->p[i] = w[i]; now->v[i] = w[3 + i];
    last->p[i] = w[7 + i]; last->v[i] = w[10 + i];
    force[i] = w[14 + i]; last_force[i] = w[17 + i];
  }
  now->buttons = (int)w[6];
  last->buttons = (int)w[13];
}

/* one 1 ms step of the stylus: m·a = f_motor + k_h(hand − p) + d_h(ẏ_hand − v) − c·v */
static void plant_step(double dt) {
  double in[IN_WORDS];
  if (seq_read(&g.input, in, IN_WORDS)) memcpy(servo_owned.in, in, sizeof in); /* else keep the last input */
  const double* c = servo_owned.in;
  if (!(c[IN_MASS] > 0.0)) return; /* no device initialised yet */
  servo_owned.last = servo_owned.now;
  memcpy(servo_owned.last_force, servo_owned.force, sizeof servo_owned.force);
  int enabled = atomic_load_explicit(&g.force_enabled, memory_order_relaxed);
  if (!enabled) memset(servo_owned.force, 0, sizeof servo_owned.force);
  sim_state* s = &servo_owned.now;
  for (int i = 0; i < 3; i++) {
    double f = servo_owned.force[i] + c[IN_HAND_K] * (c[IN_HAND + i] - s->p[i]) + c[IN_HAND_D] * (c[IN_HAND_V + i] - s->v[i]) - c[IN_DAMPING] * s->v[i];
    s->v[i] += f / c[IN_MASS] * dt;
    s->p[i] += s->v[i] * dt;
  }
  s->buttons = (int)c[IN_BUTTONS];
  atomic_fetch_add_explicit(&g.ticks, 1, memory_order_relaxed);
}

static sync_req* sync_running; /* servo thread: a synchronous callback that asked to continue */

static void run_callbacks(void) {
  for (int i = 0; i < SIM_MAX_CALLBACKS; i++) {
    if (atomic_load_explicit(&g.slot_state[i], memory_order_seq_cst) != 2) continue; /* seq_cst: pairs with hdUnschedule (Dekker) */
    HDSchedulerCallback cb = atomic_load_explicit(&g.slot_cb[i], memory_order_relaxed);
    void* data = atomic_load_explicit(&g.slot_data[i], memory_order_relaxed);
    if (cb(data) == HD_CALLBACK_DONE) {
      int two = 2;
      atomic_compare_exchange_strong(&g.slot_state[i], &two, 0);
    }
  }
  if (!sync_running) sync_running = (sync_req*)atomic_exchange(&g.sync_request, NULL);
  if (sync_running) {
    sync_req* r = sync_running;
    if (r->cb(r->data) == HD_CALLBACK_DONE) {
      sync_running = NULL;
      atomic_store_explicit(&r->done, 1, memory_order_release);
    }
  }
}

static void* servo(void* arg) {
  (void)arg;
  on_servo_thread = 1;
  struct timespec next;
  clock_gettime(CLOCK_MONOTONIC, &next);
  while (atomic_load_explicit(&g.running, memory_order_acquire)) {
    atomic_store_explicit(&g.in_tick, 1, memory_order_seq_cst);
    plant_step(1.0 / SIM_RATE_HZ);
    run_callbacks();
    if (in_frame) { /* a callback that failed mid-frame: the tick closes the frame */
      in_frame = 0;
      clamp_force(pending_force, servo_owned.force);
    }
    publish_snapshot();
    atomic_store_explicit(&g.in_tick, 0, memory_order_seq_cst);
    next.tv_nsec += 1000000000L / SIM_RATE_HZ;
    if (next.tv_nsec >= 1000000000L) { next.tv_nsec -= 1000000000L; next.tv_sec++; }
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL);
  }
  if (sync_running) { /* stopped mid-way: release its caller */
    atomic_store_explicit(&sync_running->done, 1, memory_order_release);
    sync_running = NULL;
  }
  atomic_store_explicit(&g.thread_active, 0, memory_order_release);
  return NULL;
}

static void sleep_us(long us) {
  struct timespec ts = {0, us * 1000L};
  nanosleep(&ts, NULL);
}

/* A caller (not the servo thread) waits until no tick that started before now is running. */
static void wait_tick_boundary(void) {
  if (on_servo_thread || !atomic_load(&g.running)) return;
  unsigned long t0 = atomic_load(&g.ticks);
  while (atomic_load(&g.in_tick) && atomic_load(&g.ticks) == t0 && atomic_load(&g.running)) sleep_us(50);
}

/* ---- HD API ---------------------------------------------------------------------------- */

HHD hdInitDevice(HDstring name) {
  (void)name;
  int zero = 0;
  if (!atomic_compare_exchange_strong(&g.initialized, &zero, 1)) { set_error(HD_DEVICE_ALREADY_INITIATED); return HD_INVALID_HANDLE; }
  if (!servo_active()) { /* the servo-owned state is the caller's while no scheduler runs */
    memset(&servo_owned, 0, sizeof servo_owned);
    double in[IN_WORDS] = {0};
    in[IN_MASS] = 0.08; in[IN_DAMPING] = 0.5; in[IN_HAND_K] = 300.0; in[IN_HAND_D] = 7.0;
    memcpy(servo_owned.in, in, sizeof in);
    seq_write(&g.input, in, IN_WORDS);
    publish_snapshot();
  }
  atomic_store(&g.force_enabled, 0);
  atomic_store(&g.clamp_enabled, 1);
  atomic_store(&g.ticks, 0);
  atomic_store(&g.clamped, 0);
  return 0;
}

static int bad_handle(HHD h) {
  if (!atomic_load(&g.initialized) || h != 0) { set_error(HD_BAD_HANDLE); return 1; }
  return 0;
}

HHD hdGetCurrentDevice(void) { return atomic_load(&g.initialized) ? 0 : HD_INVALID_HANDLE; }

void hdMakeCurrentDevice(HHD h) { bad_handle(h); }

void hdDisableDevice(HHD h) {
  if (!bad_handle(h)) { atomic_store(&g.force_enabled, 0); atomic_store(&g.initialized, 0); }
}

void hdEnable(HDenum cap) {
  if (cap == HD_FORCE_OUTPUT) atomic_store(&g.force_enabled, 1);
  else if (cap == HD_MAX_FORCE_CLAMPING) atomic_store(&g.clamp_enabled, 1);
  else set_error(HD_INVALID_ENUM);
}

void hdDisable(HDenum cap) {
  if (cap == HD_FORCE_OUTPUT) atomic_store(&g.force_enabled, 0); /* the servo zeroes the motors */
  else if (cap == HD_MAX_FORCE_CLAMPING) atomic_store(&g.clamp_enabled, 0);
  else set_error(HD_INVALID_ENUM);
}

HDboolean hdIsEnabled(HDenum cap) {
  return cap == HD_FORCE_OUTPUT ? (HDboolean)atomic_load(&g.force_enabled) : cap == HD_MAX_FORCE_CLAMPING ? (HDboolean)atomic_load(&g.clamp_enabled) : 0;
}

void hdStartScheduler(void) {
  int zero = 0;
  if (atomic_compare_exchange_strong(&g.running, &zero, 1)) {
    atomic_store(&g.thread_active, 1);
    if (pthread_create(&g.thread, NULL, servo, NULL) != 0) { atomic_store(&g.thread_active, 0); atomic_store(&g.running, 0); set_error(HD_INVALID_OPERATION); }
  }
}

void hdStopScheduler(void) {
  int one = 1;
  if (atomic_compare_exchange_strong(&g.running, &one, 0)) pthread_join(g.thread, NULL);
}

HDSchedulerHandle hdScheduleAsynchronous(HDSchedulerCallback cb, void* data, HDushort priority) {
  (void)priority;
  if (!cb) { set_error(HD_INVALID_VALUE); return 0; }
  for (int i = 0; i < SIM_MAX_CALLBACKS; i++) {
    int zero = 0;
    if (atomic_compare_exchange_strong(&g.slot_state[i], &zero, 1)) {
      atomic_store_explicit(&g.slot_cb[i], cb, memory_order_relaxed);
      atomic_store_explicit(&g.slot_data[i], data, memory_order_relaxed);
      atomic_store_explicit(&g.slot_state[i], 2, memory_order_release);
      return (HDSchedulerHandle)(i + 1);
    }
  }
  set_error(HD_SCHEDULER_FULL);
  return 0;
}

/* Runs `cb` on the servo thread, once per tick until it returns HD_CALLBACK_DONE, and returns
 * then (as the SDK does); inline in the caller's thread while no scheduler runs. */
void hdScheduleSynchronous(HDSchedulerCallback cb, void* data, HDushort priority) {
  (void)priority;
  if (!cb) { set_error(HD_INVALID_VALUE); return; }
  if (on_servo_thread || !atomic_load(&g.running)) {
    while (cb(data) == HD_CALLBACK_CONTINUE) {
    }
    return;
  }
  sync_req r = {cb, data, 0};
  void* expected = NULL;
  while (!atomic_compare_exchange_weak(&g.sync_request, &expected, &r)) { /* another caller's request is pending */
    expected = NULL;
    if (!atomic_load(&g.running)) { while (cb(data) == HD_CALLBACK_CONTINUE) { } return; }
    sleep_us(100);
  }
  while (!atomic_load_explicit(&r.done, memory_order_acquire)) {
    if (!atomic_load(&g.running)) {
      void* mine = &r;
      if (atomic_compare_exchange_strong(&g.sync_request, &mine, NULL)) { /* never taken */
        while (cb(data) == HD_CALLBACK_CONTINUE) {
        }
        return;
      }
    }
    sleep_us(100);
  }
}

/* After this returns the callback no longer runs (the caller waits for the current tick). */
void hdUnschedule(HDSchedulerHandle h) {
  if (h >= 1 && h <= SIM_MAX_CALLBACKS) {
    atomic_store_explicit(&g.slot_state[h - 1], 0, memory_order_seq_cst);
    wait_tick_boundary();
  } else set_error(HD_INVALID_VALUE);
}

void hdBeginFrame(HHD h) {
  if (bad_handle(h)) return;
  if (in_frame) set_error(HD_ILLEGAL_BEGIN);
  in_frame = 1;
  if (on_servo_thread || !servo_active()) memcpy(pending_force, servo_owned.force, sizeof pending_force);
  else { sim_state a, b; double lf[3]; read_snapshot(&a, &b, pending_force, lf); }
}

void hdEndFrame(HHD h) {
  if (bad_handle(h)) return;
  if (!in_frame) set_error(HD_ILLEGAL_END);
  in_frame = 0;
  if (on_servo_thread || !servo_active()) clamp_force(pending_force, servo_owned.force);
  else set_error(HD_INVALID_OPERATION); /* forces are committed by servo-loop callbacks */
}

static void transform_of(const sim_state* s, double m[16]) {
  memset(m, 0, 16 * sizeof(double));
  m[0] = m[5] = m[10] = m[15] = 1.0; /* the simulated gimbal stays level */
  for (int i = 0; i < 3; i++) m[12 + i] = s->p[i] * 1e3;
}

/* the state this thread sees: the servo thread's own, else the last published tick */
static void state_view(sim_state* now, sim_state* last, double force[3], double last_force[3]) {
  if (on_servo_thread || !servo_active()) {
    *now = servo_owned.now; *last = servo_owned.last;
    memcpy(force, servo_owned.force, 3 * sizeof(double));
    memcpy(last_force, servo_owned.last_force, 3 * sizeof(double));
  } else read_snapshot(now, last, force, last_force);
}

void hdGetDoublev(HDenum what, HDdouble* out) {
  if (!out) { set_error(HD_INVALID_VALUE); return; }
  if (what == HD_NOMINAL_MAX_FORCE) { out[0] = SIM_MAX_FORCE; return; }
  if (what == HD_NOMINAL_MAX_CONTINUOUS_FORCE) { out[0] = SIM_MAX_CONTINUOUS_FORCE; return; }
  if (what == HD_UPDATE_RATE) { out[0] = SIM_RATE_HZ; return; }
  sim_state now, last;
  double force[3], last_force[3];
  state_view(&now, &last, force, last_force);
  switch (what) {
    case HD_CURRENT_POSITION: for (int i = 0; i < 3; i++) out[i] = now.p[i] * 1e3; break;
    case HD_LAST_POSITION: for (int i = 0; i < 3; i++) out[i] = last.p[i] * 1e3; break;
    case HD_CURRENT_VELOCITY: for (int i = 0; i < 3; i++) out[i] = now.v[i] * 1e3; break;
    case HD_LAST_VELOCITY: for (int i = 0; i < 3; i++) out[i] = last.v[i] * 1e3; break;
    case HD_CURRENT_TRANSFORM: transform_of(&now, out); break;
    case HD_LAST_TRANSFORM: transform_of(&last, out); break;
    case HD_CURRENT_FORCE: for (int i = 0; i < 3; i++) out[i] = in_frame ? pending_force[i] : force[i]; break;
    case HD_LAST_FORCE: for (int i = 0; i < 3; i++) out[i] = last_force[i]; break;
    default: set_error(HD_INVALID_ENUM);
  }
}

void hdGetIntegerv(HDenum what, HDint* out) {
  if (!out) { set_error(HD_INVALID_VALUE); return; }
  if (what == HD_UPDATE_RATE) { out[0] = SIM_RATE_HZ; return; }
  if (what == HD_INPUT_DOF) { out[0] = 6; return; }
  if (what == HD_OUTPUT_DOF) { out[0] = 3; return; }
  if (what != HD_CURRENT_BUTTONS && what != HD_LAST_BUTTONS) { set_error(HD_INVALID_ENUM); return; }
  sim_state now, last;
  double force[3], last_force[3];
  state_view(&now, &last, force, last_force);
  out[0] = what == HD_CURRENT_BUTTONS ? now.buttons : last.buttons;
}

void hdSetDoublev(HDenum what, const HDdouble* in) {
  if (!in) set_error(HD_INVALID_VALUE);
  else if (what != HD_CURRENT_FORCE) set_error(HD_INVALID_ENUM);
  else if (!in_frame) set_error(HD_INVALID_OPERATION); /* forces are set inside a frame */
  else memcpy(pending_force, in, 3 * sizeof(double));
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
  HDErrorInfo e;
  e.errorCode = atomic_exchange(&g.error, HD_SUCCESS);
  e.internalErrorCode = 0;
  e.hHD = 0;
  return e;
}

/* ---- scripting extensions (simulator only) --------------------------------------------- */

/* read-modify-write of the input words by non-servo threads: writers exclude each other in
 * seq_write; the read of the current values first is retried until consistent */
static void update_input(void (*edit)(double* in, const void* arg), const void* arg) {
  double in[IN_WORDS];
  while (!seq_read(&g.input, in, IN_WORDS)) sched_yield();
  edit(in, arg);
  seq_write(&g.input, in, IN_WORDS);
}

typedef struct { const double *p, *v; double k, d; } hand_arg;
static void edit_hand(double* in, const void* a) {
  const hand_arg* h = (const hand_arg*)a;
  for (int i = 0; i < 3; i++) { in[IN_HAND + i] = h->p[i]; in[IN_HAND_V + i] = h->v ? h->v[i] : 0.0; }
  if (h->k >= 0 && h->k == h->k) in[IN_HAND_K] = h->k;
  if (h->d >= 0 && h->d == h->d) in[IN_HAND_D] = h->d;
}

/* Hand target position [m] and velocity [m/s], device base; the hand pulls the stylus with
 * `stiffness` [N/m] and `damping` [N·s/m] (defaults 300 and 7). */
void teleskill_hd_sim_set_hand(const double position[3], const double velocity[3], double stiffness, double damping) {
  hand_arg a = {position, velocity, stiffness, damping};
  update_input(edit_hand, &a);
}

static void edit_buttons(double* in, const void* a) { in[IN_BUTTONS] = *(const int*)a; }
void teleskill_hd_sim_set_buttons(int buttons) { update_input(edit_buttons, &buttons); }

/* Stylus position [m], velocity [m/s], motor force [N]; servo ticks run; forces clamped. */
void teleskill_hd_sim_state(double position[3], double velocity[3], double force[3], unsigned long* ticks, unsigned long* clamped) {
  sim_state now, last;
  double f[3], lf[3];
  state_view(&now, &last, f, lf);
  int enabled = atomic_load(&g.force_enabled);
  for (int i = 0; i < 3; i++) { position[i] = now.p[i]; velocity[i] = now.v[i]; force[i] = enabled ? f[i] : 0.0; }
  *ticks = atomic_load(&g.ticks);
  *clamped = atomic_load(&g.clamped);
}

typedef struct { double m, c; } plant_arg;
static void edit_plant(double* in, const void* a) {
  const plant_arg* p = (const plant_arg*)a;
  if (p->m > 0) in[IN_MASS] = p->m;
  if (p->c >= 0) in[IN_DAMPING] = p->c;
}

/* Stylus mass [kg] and viscous damping [N·s/m] (defaults 0.08 and 0.5). */
void teleskill_hd_sim_set_plant(double mass, double damping) {
  plant_arg a = {mass, damping};
  update_input(edit_plant, &a);
}
