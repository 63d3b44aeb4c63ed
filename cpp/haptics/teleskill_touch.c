/* teleskill Touch / Touch X driver: see teleskill_touch.h. Converts types and units only;
 * every decision (mapping, passivity, clamping policy above the device limit) lives in the
 * teleop loop core. */
#include "teleskill_touch.h"

#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef TELESKILL_HAVE_OPENHAPTICS
#include <HD/hd.h>
#else
#include "hd_teleskill_sim.h"
#endif

struct tsk_touch {
  pthread_mutex_t lock;
  HHD device;
  HDSchedulerHandle servo;
  double scale, max_force;
  double command[3];
  tsk_touch_state state;
  unsigned int last_error;
  char message[128];
};

static void note_error(tsk_touch* t, HDErrorInfo e, const char* where) {
  t->state.errors++;
  t->last_error = e.errorCode;
  snprintf(t->message, sizeof t->message, "%s: HD error 0x%04x (internal %d)", where, e.errorCode, e.internalErrorCode);
}

static HDCallbackCode servo_callback(void* user) {
  tsk_touch* t = (tsk_touch*)user;
  double p_mm[3], v_mm[3], m[16], f[3];
  HDint buttons = 0;
  hdBeginFrame(t->device);
  hdGetDoublev(HD_CURRENT_POSITION, p_mm);
  hdGetDoublev(HD_CURRENT_VELOCITY, v_mm);
  hdGetDoublev(HD_CURRENT_TRANSFORM, m);
  hdGetIntegerv(HD_CURRENT_BUTTONS, &buttons);
  pthread_mutex_lock(&t->lock);
  double n = 0.0;
  for (int i = 0; i < 3; i++) { f[i] = t->command[i] * t->scale; n += f[i] * f[i]; }
  n = sqrt(n);
  int clamp = n > t->max_force;
  for (int i = 0; i < 3; i++) if (clamp) f[i] *= t->max_force / n;
  pthread_mutex_unlock(&t->lock);
  hdSetDoublev(HD_CURRENT_FORCE, f);
  hdEndFrame(t->device);
  HDErrorInfo e = hdGetError();
  pthread_mutex_lock(&t->lock);
  for (int i = 0; i < 3; i++) {
    t->state.position[i] = p_mm[i] * 1e-3;
    t->state.velocity[i] = v_mm[i] * 1e-3;
    t->state.force[i] = f[i];
  }
  memcpy(t->state.transform, m, sizeof m);
  for (int i = 12; i < 15; i++) t->state.transform[i] *= 1e-3;
  t->state.buttons = buttons;
  t->state.ticks++;
  if (clamp) t->state.clamped++;
  if (HD_DEVICE_ERROR(e)) note_error(t, e, "servo");
  pthread_mutex_unlock(&t->lock);
  return HD_CALLBACK_CONTINUE;
}

static char open_message[128];

int tsk_touch_open(double force_scale, tsk_touch** out) {
  if (!out || !(force_scale >= 0.0) || isinf(force_scale)) return -1;
  tsk_touch* t = (tsk_touch*)calloc(1, sizeof *t);
  if (!t) return -2;
  pthread_mutex_init(&t->lock, NULL);
  t->scale = force_scale;
  t->device = hdInitDevice(HD_DEFAULT_DEVICE);
  HDErrorInfo e = hdGetError();
  if (HD_DEVICE_ERROR(e)) {
    snprintf(open_message, sizeof open_message, "hdInitDevice: HD error 0x%04x", e.errorCode);
    pthread_mutex_destroy(&t->lock);
    free(t);
    return -3;
  }
  hdGetDoublev(HD_NOMINAL_MAX_FORCE, &t->max_force);
  hdEnable(HD_FORCE_OUTPUT);
  t->servo = hdScheduleAsynchronous(servo_callback, t, HD_MAX_SCHEDULER_PRIORITY);
  hdStartScheduler();
  e = hdGetError();
  if (HD_DEVICE_ERROR(e)) {
    snprintf(open_message, sizeof open_message, "start: HD error 0x%04x", e.errorCode);
    hdStopScheduler();
    hdUnschedule(t->servo);
    hdDisableDevice(t->device);
    pthread_mutex_destroy(&t->lock);
    free(t);
    return -4;
  }
  *out = t;
  return 0;
}

void tsk_touch_set_force(tsk_touch* t, const double force[3]) {
  if (!t || !force) return;
  int ok = isfinite(force[0]) && isfinite(force[1]) && isfinite(force[2]);
  pthread_mutex_lock(&t->lock);
  for (int i = 0; i < 3; i++) t->command[i] = ok ? force[i] : 0.0;
  pthread_mutex_unlock(&t->lock);
}

int tsk_touch_set_scale(tsk_touch* t, double force_scale) {
  if (!t || !(force_scale >= 0.0) || isinf(force_scale)) return -1;
  pthread_mutex_lock(&t->lock);
  t->scale = force_scale;
  pthread_mutex_unlock(&t->lock);
  return 0;
}

void tsk_touch_read(const tsk_touch* t, tsk_touch_state* out) {
  if (!t || !out) return;
  tsk_touch* m = (tsk_touch*)t;
  pthread_mutex_lock(&m->lock);
  *out = t->state;
  pthread_mutex_unlock(&m->lock);
}

double tsk_touch_max_force(const tsk_touch* t) { return t ? t->max_force : 0.0; }

unsigned int tsk_touch_last_error(const tsk_touch* t, char* buf, size_t len) {
  const char* msg = t ? t->message : open_message;
  if (buf && len) { strncpy(buf, msg, len - 1); buf[len - 1] = '\0'; }
  return t ? t->last_error : 0;
}

void tsk_touch_close(tsk_touch* t) {
  if (!t) return;
  double zero[3] = {0, 0, 0};
  tsk_touch_set_force(t, zero);
  hdStopScheduler();
  hdUnschedule(t->servo);
  hdDisableDevice(t->device);
  pthread_mutex_destroy(&t->lock);
  free(t);
}
