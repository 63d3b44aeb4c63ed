/* The Touch driver against the HD simulator: units (mm → m), transform layout, force scale,
 * clamp at HD_NOMINAL_MAX_FORCE, errors, teardown. */
#include <math.h>
#include <stdio.h>
#include <time.h>

#include "hd_teleskill_sim.h"
#include "teleskill_touch.h"

static int failures = 0;
#define CHECK(c) do { if (!(c)) { fprintf(stderr, "%s:%d: CHECK(%s) failed\n", __FILE__, __LINE__, #c); failures++; } } while (0)

static void sleep_ms(int ms) {
  struct timespec ts = {ms / 1000, (ms % 1000) * 1000000L};
  nanosleep(&ts, NULL);
}

int main(void) {
  tsk_touch* t = NULL;
  CHECK(tsk_touch_open(NAN, &t) == -1);
  CHECK(tsk_touch_open(1.0, &t) == 0 && t);
  CHECK(fabs(tsk_touch_max_force(t) - 3.3) < 1e-12);
  /* the hand holds the stylus at +20 mm x with a stiff grip; nothing commanded */
  const double hand[3] = {0.02, 0.0, 0.0};
  teleskill_hd_sim_set_hand(hand, NULL, 300.0, 7.0);
  teleskill_hd_sim_set_buttons(2);
  sleep_ms(600);
  tsk_touch_state s;
  tsk_touch_read(t, &s);
  CHECK(s.ticks > 300);
  CHECK(fabs(s.position[0] - 0.02) < 2e-4); /* mm from the device, m here */
  CHECK(fabs(s.transform[12] - s.position[0]) < 1e-12 && s.transform[15] == 1.0 && s.transform[3] == 0.0);
  CHECK(s.buttons == 2);
  /* a 1.5 N push along −x at scale 0.5 displaces the held stylus by 0.75 N / 300 N/m */
  const double f[3] = {-1.5, 0.0, 0.0};
  tsk_touch_set_force(t, f);
  CHECK(tsk_touch_set_scale(t, 0.5) == 0 && tsk_touch_set_scale(t, -1.0) == -1);
  sleep_ms(600);
  tsk_touch_read(t, &s);
  CHECK(fabs(s.force[0] + 0.75) < 1e-12);
  CHECK(fabs(s.position[0] - (0.02 - 0.75 / 300.0)) < 2e-4);
  /* beyond the device maximum: clamped to 3.3 N, direction kept */
  const double big[3] = {0.0, 30.0, 40.0};
  tsk_touch_set_scale(t, 1.0);
  tsk_touch_set_force(t, big);
  sleep_ms(100);
  tsk_touch_read(t, &s);
  CHECK(fabs(sqrt(s.force[1] * s.force[1] + s.force[2] * s.force[2]) - 3.3) < 1e-12);
  CHECK(fabs(s.force[2] / s.force[1] - 4.0 / 3.0) < 1e-12);
  CHECK(s.clamped > 0);
  const double nan3[3] = {NAN, 0, 0};
  tsk_touch_set_force(t, nan3);
  sleep_ms(20);
  tsk_touch_read(t, &s);
  CHECK(s.force[0] == 0.0 && s.force[1] == 0.0);
  CHECK(s.errors == 0);
  char msg[128];
  CHECK(tsk_touch_last_error(t, msg, sizeof msg) == 0 && msg[0] == '\0');
  /* a second device cannot be opened while the first is: an error, reported */
  tsk_touch* t2 = NULL;
  CHECK(tsk_touch_open(1.0, &t2) == -3 && t2 == NULL);
  tsk_touch_last_error(NULL, msg, sizeof msg);
  CHECK(msg[0] != '\0');
  tsk_touch_close(t);
  tsk_touch_close(NULL);
  /* after teardown the device opens again */
  CHECK(tsk_touch_open(1.0, &t) == 0);
  tsk_touch_close(t);
  if (failures) fprintf(stderr, "%d failures\n", failures);
  else printf("test_touch_sim: all checks passed\n");
  return failures ? 1 : 0;
}
