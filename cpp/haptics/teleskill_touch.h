/* teleskill Touch / Touch X driver over the OpenHaptics HD API: a 1 kHz servo callback reads
 * the stylus (mm → m, column-major transform, velocity, buttons) and renders the commanded
 * force, scaled at run time and clamped to HD_NOMINAL_MAX_FORCE; device errors (hdGetError)
 * are recorded, never thrown. Built against the real SDK when found, else against the
 * teleskill HD simulator (same entry points). Thread-safety: every function may be called
 * from any thread; the servo callback and the callers share one mutex. */
#ifndef TELESKILL_TOUCH_H
#define TELESKILL_TOUCH_H
#include <stddef.h>
#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
  double position[3];   /* stylus tip [m], device base */
  double velocity[3];   /* [m/s] */
  double transform[16]; /* 4×4 column-major, translation in m */
  int buttons;          /* HD_DEVICE_BUTTON_* bits */
  double force[3];      /* force rendered at the last servo tick [N] */
  unsigned long ticks;  /* servo ticks run */
  unsigned long clamped; /* ticks whose force was clamped to the device maximum */
  unsigned long errors; /* device errors seen */
} tsk_touch_state;

typedef struct tsk_touch tsk_touch;

/* Opens the default device, enables force output, schedules the servo callback and starts the
 * scheduler. `force_scale` (finite, ≥ 0) multiplies every commanded force. Returns 0 or a
 * negative code (message in tsk_touch_last_error of the NULL device). */
int tsk_touch_open(double force_scale, tsk_touch** out);
/* Commands a force [N, device base]; a non-finite value commands zero. */
void tsk_touch_set_force(tsk_touch* t, const double force[3]);
int tsk_touch_set_scale(tsk_touch* t, double force_scale);
/* Copies the state of the last servo tick. */
void tsk_touch_read(const tsk_touch* t, tsk_touch_state* out);
/* Largest force the device renders [N] (HD_NOMINAL_MAX_FORCE). */
double tsk_touch_max_force(const tsk_touch* t);
/* The last device error as text (empty if none); returns its HD error code. */
unsigned int tsk_touch_last_error(const tsk_touch* t, char* buf, size_t len);
/* Zero force, unschedule, stop the scheduler, disable the device, free. NULL is a no-op. */
void tsk_touch_close(tsk_touch* t);

#ifdef __cplusplus
}
#endif
#endif
