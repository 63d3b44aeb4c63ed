/* teleskill SpaceMouse leader over libspnav (spacenavd): motion → twist with a drift filter,
 * a continuous dead band and scaling; buttons → the operating-mode state machine of thesis
 * §7.4.2 (teleoperation / autonomous skill / collaboration with a zero-stiffness axis), with
 * debouncing. The filter is plain C with no I/O (testable alone); the device part only
 * converts libspnav events into filter calls.
 *
 * Axes: as libspnav reports them (spacenavd flips the sign of z and rz of a serial Magellan so
 * every device follows the Spaceball convention); the twist is linear then angular. */
#ifndef TELESKILL_SPACEMOUSE_H
#define TELESKILL_SPACEMOUSE_H
#ifdef __cplusplus
extern "C" {
#endif

typedef enum { TSK_SM_TELEOPERATION = 0, TSK_SM_AUTONOMOUS = 1, TSK_SM_COLLABORATION = 2 } tsk_sm_mode;

typedef struct {
  double full_scale;      /* device counts at full deflection (Magellan ≈ 350) */
  double dead_band;       /* on the normalised, drift-corrected reading [-] */
  double linear_scale;    /* m/s at full deflection */
  double angular_scale;   /* rad/s at full deflection */
  double drift_window;    /* |normalised reading| below this on all axes = at rest [-] */
  double drift_time;      /* time constant of the at-rest zero estimate [s] */
  double debounce;        /* presses of one button closer than this are contact bounce [s] */
  int free_axis;          /* axis (0..5) given zero stiffness in collaboration mode */
} tsk_sm_config;

typedef struct {
  tsk_sm_config cfg;
  double raw[6];          /* last reading, normalised */
  double bias[6];         /* drift estimate, normalised */
  int button_down[16];
  double last_accept[16];
  tsk_sm_mode mode;
  unsigned long presses, bounces;
} tsk_sm_filter;

void tsk_sm_config_default(tsk_sm_config* cfg);
/* Returns 0, or -1 for an invalid config (non-finite, negative, dead band ≥ 1, axis ∉ 0..5). */
int tsk_sm_filter_init(tsk_sm_filter* f, const tsk_sm_config* cfg);
/* One motion reading in device counts. */
void tsk_sm_filter_motion(tsk_sm_filter* f, const int counts[6]);
/* Advances the drift filter by dt [s] and writes the twist [m/s, rad/s]; zero in autonomous
 * mode; in collaboration mode the free axis is zero (the in-site human guides it). */
void tsk_sm_filter_twist(tsk_sm_filter* f, double dt, double twist[6]);
/* A button edge at time `now` [s]. Button 0: teleoperation ↔ autonomous; button 1:
 * teleoperation/autonomous → collaboration → teleoperation. */
void tsk_sm_filter_button(tsk_sm_filter* f, int button, int pressed, double now);

/* ---- device (libspnav) ---- */
/* Connects to spacenavd. Returns 0 or -1 (daemon not running). */
int tsk_sm_device_open(void);
/* Drains pending events into the filter; returns the number of events read. */
int tsk_sm_device_poll(tsk_sm_filter* f, double now);
void tsk_sm_device_close(void);

#ifdef __cplusplus
}
#endif
#endif
