#include "teleskill_spacemouse.h"

#include <math.h>
#include <spnav.h>
#include <string.h>

void tsk_sm_config_default(tsk_sm_config* c) {
  c->full_scale = 350.0;
  c->dead_band = 0.1;
  c->linear_scale = 0.1;
  c->angular_scale = 0.5;
  c->drift_window = 0.08;
  c->drift_time = 1.0;
  c->debounce = 0.05;
  c->free_axis = 2;
}

static int finite_nonneg(double v) { return isfinite(v) && v >= 0.0; }

int tsk_sm_filter_init(tsk_sm_filter* f, const tsk_sm_config* c) {
  if (!f || !c) return -1;
  if (!(isfinite(c->full_scale) && c->full_scale > 0) || !finite_nonneg(c->dead_band) || c->dead_band >= 1.0 ||
      !finite_nonneg(c->linear_scale) || !finite_nonneg(c->angular_scale) || !finite_nonneg(c->drift_window) ||
      !(isfinite(c->drift_time) && c->drift_time > 0) || !finite_nonneg(c->debounce) || c->free_axis < 0 || c->free_axis > 5)
    return -1;
  memset(f, 0, sizeof *f);
  f->cfg = *c;
  for (int i = 0; i < 16; i++) f->last_accept[i] = -INFINITY;
  f->mode = TSK_SM_TELEOPERATION;
  return 0;
}

void tsk_sm_filter_motion(tsk_sm_filter* f, const int counts[6]) {
  for (int i = 0; i < 6; i++) f->raw[i] = counts[i] / f->cfg.full_scale;
}

/* continuous dead band x ↦ sign(x)·max(|x| − b, 0), rescaled so full deflection stays 1 */
static double dead_band(double x, double b) {
  double m = fabs(x) - b;
  if (m <= 0.0) return 0.0;
  return copysign(m / (1.0 - b), x);
}

void tsk_sm_filter_twist(tsk_sm_filter* f, double dt, double twist[6]) {
  int at_rest = 1;
  for (int i = 0; i < 6; i++) at_rest &= fabs(f->raw[i]) < f->cfg.drift_window;
  if (at_rest && isfinite(dt) && dt > 0) {
    /* the zero of a released puck drifts slowly: track it only while every axis is near rest */
    double a = dt / f->cfg.drift_time;
    if (a > 1.0) a = 1.0;
    for (int i = 0; i < 6; i++) f->bias[i] += (f->raw[i] - f->bias[i]) * a;
  }
  for (int i = 0; i < 6; i++) {
    double s = i < 3 ? f->cfg.linear_scale : f->cfg.angular_scale;
    twist[i] = dead_band(f->raw[i] - f->bias[i], f->cfg.dead_band) * s;
  }
  if (f->mode == TSK_SM_AUTONOMOUS)
    for (int i = 0; i < 6; i++) twist[i] = 0.0;
  else if (f->mode == TSK_SM_COLLABORATION)
    twist[f->cfg.free_axis] = 0.0;
}

void tsk_sm_filter_button(tsk_sm_filter* f, int b, int pressed, double now) {
  if (b < 0 || b >= 16) return;
  int was = f->button_down[b];
  f->button_down[b] = pressed != 0;
  if (!pressed || was) return;
  if (now - f->last_accept[b] < f->cfg.debounce) { f->bounces++; return; }
  f->last_accept[b] = now;
  f->presses++;
  if (b == 0) f->mode = f->mode == TSK_SM_AUTONOMOUS ? TSK_SM_TELEOPERATION : TSK_SM_AUTONOMOUS;
  else if (b == 1) f->mode = f->mode == TSK_SM_COLLABORATION ? TSK_SM_TELEOPERATION : TSK_SM_COLLABORATION;
}

int tsk_sm_device_open(void) { return spnav_open() == -1 ? -1 : 0; }

int tsk_sm_device_poll(tsk_sm_filter* f, double now) {
  spnav_event ev;
  int n = 0;
  while (spnav_poll_event(&ev)) {
    n++;
    if (ev.type == SPNAV_EVENT_MOTION) {
      int c[6] = {ev.motion.x, ev.motion.y, ev.motion.z, ev.motion.rx, ev.motion.ry, ev.motion.rz};
      tsk_sm_filter_motion(f, c);
    } else if (ev.type == SPNAV_EVENT_BUTTON) {
      tsk_sm_filter_button(f, ev.button.bnum, ev.button.press, now);
    }
  }
  return n;
}

void tsk_sm_device_close(void) { spnav_close(); }
