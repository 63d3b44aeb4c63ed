/* The SpaceMouse filter alone (no daemon): dead band, scaling, drift filter, mode machine. */
#include <math.h>
#include <stdio.h>

#include "teleskill_spacemouse.h"

static int failures = 0;
#define CHECK(c) do { if (!(c)) { fprintf(stderr, "%s:%d: CHECK(%s) failed\n", __FILE__, __LINE__, #c); failures++; } } while (0)

int main(void) {
  tsk_sm_config c;
  tsk_sm_config_default(&c);
  tsk_sm_filter f;
  tsk_sm_config bad = c;
  bad.dead_band = 1.0;
  CHECK(tsk_sm_filter_init(&f, &bad) == -1);
  bad = c;
  bad.drift_time = NAN;
  CHECK(tsk_sm_filter_init(&f, &bad) == -1);
  CHECK(tsk_sm_filter_init(&f, &c) == 0);
  double tw[6];
  /* full deflection → full scale; inside the dead band → 0; continuous at its edge */
  int full[6] = {350, -350, 0, 0, 0, 175};
  tsk_sm_filter_motion(&f, full);
  tsk_sm_filter_twist(&f, 1e-3, tw);
  CHECK(fabs(tw[0] - 0.1) < 1e-12 && fabs(tw[1] + 0.1) < 1e-12 && tw[2] == 0.0);
  CHECK(fabs(tw[5] - (0.5 - 0.1) / 0.9 * 0.5) < 1e-12);
  int small[6] = {30, 0, 0, 0, 0, 0};
  tsk_sm_filter_motion(&f, small);
  tsk_sm_filter_twist(&f, 1e-3, tw);
  CHECK(tw[0] == 0.0);
  /* drift: a 20-count offset at rest is learned with τ = 1 s (1 − e⁻³ after 3 s) */
  tsk_sm_filter_init(&f, &c);
  int off[6] = {20, 0, 0, 0, 0, 0};
  tsk_sm_filter_motion(&f, off);
  for (int k = 0; k < 3000; k++) tsk_sm_filter_twist(&f, 1e-3, tw);
  CHECK(fabs(f.bias[0] - 20.0 / 350.0 * (1 - exp(-3.0))) < 1e-4);
  /* a deflection freezes the estimate */
  double b = f.bias[0];
  int defl[6] = {200, 0, 0, 0, 0, 0};
  tsk_sm_filter_motion(&f, defl);
  for (int k = 0; k < 1000; k++) tsk_sm_filter_twist(&f, 1e-3, tw);
  CHECK(f.bias[0] == b);
  CHECK(fabs(tw[0] - (200.0 / 350.0 - b - 0.1) / 0.9 * 0.1) < 1e-12);
  /* modes with debouncing */
  tsk_sm_filter_button(&f, 0, 1, 1.00);
  CHECK(f.mode == TSK_SM_AUTONOMOUS);
  tsk_sm_filter_button(&f, 0, 0, 1.01);
  tsk_sm_filter_button(&f, 0, 1, 1.02); /* bounce */
  CHECK(f.mode == TSK_SM_AUTONOMOUS && f.bounces == 1);
  tsk_sm_filter_twist(&f, 1e-3, tw);
  CHECK(tw[0] == 0.0);
  tsk_sm_filter_button(&f, 0, 0, 1.2);
  tsk_sm_filter_button(&f, 1, 1, 1.3);
  CHECK(f.mode == TSK_SM_COLLABORATION);
  int xz[6] = {200, 0, 200, 0, 0, 0};
  tsk_sm_filter_motion(&f, xz);
  tsk_sm_filter_twist(&f, 1e-3, tw);
  CHECK(tw[2] == 0.0 && tw[0] > 0.0);
  tsk_sm_filter_button(&f, 1, 0, 1.4);
  tsk_sm_filter_button(&f, 1, 1, 1.5);
  CHECK(f.mode == TSK_SM_TELEOPERATION);
  tsk_sm_filter_button(&f, 0, 0, 1.6);
  tsk_sm_filter_button(&f, 0, 1, 1.7);
  CHECK(f.mode == TSK_SM_AUTONOMOUS);
  tsk_sm_filter_button(&f, 99, 1, 2.0); /* out of range: ignored */
  if (failures) fprintf(stderr, "%d failures\n", failures);
  else printf("test_spacemouse_filter: all checks passed\n");
  return failures ? 1 : 0;
}
