/* The HD simulator's lock-free hand-off under concurrency (run it under ThreadSanitizer too:
 * tests/python/test_teleop_haptics_sim.py builds it with -fsanitize=thread): a servo callback
 * rendering a spring, two scripting threads moving the hand, a reader polling the state
 * outside the servo loop, synchronous calls, and a callback scheduled and unscheduled over and
 * over whose data is invalidated right after hdUnschedule returns — it must never run after
 * that. */
#define _GNU_SOURCE
#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <time.h>

#include "hd_teleskill_sim.h"

static atomic_int stop, failures;
static atomic_long servo_calls, sync_calls, late_calls;

#define CHECK(c) do { if (!(c)) { fprintf(stderr, "%s:%d: CHECK(%s) failed\n", __FILE__, __LINE__, #c); atomic_fetch_add(&failures, 1); } } while (0)

static HDCallbackCode spring(void* u) {
  (void)u;
  double p[3], f[3];
  hdBeginFrame(hdGetCurrentDevice());
  hdGetDoublev(HD_CURRENT_POSITION, p);
  for (int i = 0; i < 3; i++) f[i] = -0.1 * p[i]; /* 0.1 N/mm towards the origin */
  hdSetDoublev(HD_CURRENT_FORCE, f);
  hdEndFrame(hdGetCurrentDevice());
  atomic_fetch_add(&servo_calls, 1);
  return HD_CALLBACK_CONTINUE;
}

typedef struct { atomic_int valid; } guarded;
static HDCallbackCode guarded_cb(void* u) {
  guarded* g = (guarded*)u;
  if (!atomic_load(&g->valid)) atomic_fetch_add(&late_calls, 1);
  return HD_CALLBACK_CONTINUE;
}

static HDCallbackCode copy_position(void* u) {
  hdGetDoublev(HD_CURRENT_POSITION, (double*)u);
  atomic_fetch_add(&sync_calls, 1);
  return HD_CALLBACK_DONE;
}

static void* hand_mover(void* arg) {
  double sign = *(double*)arg;
  for (long k = 0; !atomic_load(&stop); k++) {
    double x = sign * 0.01 * (double)(k % 7);
    double p[3] = {x, 2 * x, 3 * x}, v[3] = {0, 0, 0};
    teleskill_hd_sim_set_hand(p, v, 300.0, 7.0);
    teleskill_hd_sim_set_buttons((int)(k & 3));
  }
  return NULL;
}

static void* reader(void* arg) {
  (void)arg;
  while (!atomic_load(&stop)) {
    double p[3], v[3], f[3], q[3];
    unsigned long ticks, clamped;
    teleskill_hd_sim_state(p, v, f, &ticks, &clamped);
    hdGetDoublev(HD_CURRENT_POSITION, q);
    CHECK(isfinite(p[0]) && isfinite(v[1]) && isfinite(f[2]) && isfinite(q[0]));
    double s[3];
    hdScheduleSynchronous(copy_position, s, HD_MAX_SCHEDULER_PRIORITY);
    CHECK(isfinite(s[0]) && fabs(s[2]) < 1e3);
  }
  return NULL;
}

int main(void) {
  HHD h = hdInitDevice(HD_DEFAULT_DEVICE);
  CHECK(h == 0 && !HD_DEVICE_ERROR(hdGetError()));
  hdEnable(HD_FORCE_OUTPUT);
  HDSchedulerHandle sh = hdScheduleAsynchronous(spring, NULL, HD_MAX_SCHEDULER_PRIORITY);
  hdStartScheduler();
  pthread_t t[3];
  double plus = 1.0, minus = -1.0;
  pthread_create(&t[0], NULL, hand_mover, &plus);
  pthread_create(&t[1], NULL, hand_mover, &minus);
  pthread_create(&t[2], NULL, reader, NULL);
  for (int k = 0; k < 200; k++) {
    guarded g;
    atomic_store(&g.valid, 1);
    HDSchedulerHandle gh = hdScheduleAsynchronous(guarded_cb, &g, HD_MAX_SCHEDULER_PRIORITY);
    CHECK(gh != 0);
    struct timespec ts = {0, 3000000L};
    nanosleep(&ts, NULL);
    hdUnschedule(gh);
    atomic_store(&g.valid, 0); /* after hdUnschedule the callback must not run again */
    nanosleep(&ts, NULL);
  }
  atomic_store(&stop, 1);
  for (int i = 0; i < 3; i++) pthread_join(t[i], NULL);
  hdStopScheduler();
  hdUnschedule(sh);
  hdDisableDevice(h);
  CHECK(atomic_load(&servo_calls) > 600); /* ≈ 1.2 s at 1 kHz, on a loaded machine */
  CHECK(atomic_load(&sync_calls) > 10);
  CHECK(atomic_load(&late_calls) == 0);
  CHECK(!HD_DEVICE_ERROR(hdGetError()));
  printf("test_hd_sim_threads: servo %ld, sync %ld, late %ld, failures %d\n", atomic_load(&servo_calls), atomic_load(&sync_calls), atomic_load(&late_calls), atomic_load(&failures));
  return atomic_load(&failures) ? 1 : 0;
}
