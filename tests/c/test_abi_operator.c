/* C ABI contract test, operator commands (the console's operator_command_t on the controller
 * side): tsk_operator_gate validates against its bounds, ramps at the configured rate (values
 * computed here from the rate, not read back), refuses with a reason and changes nothing, and
 * tsk_robot_set_stiffness changes what the loop core's controller does on the built-in
 * simulator (with no translational stiffness a 2 cm target does not pull the arm). */
#include <teleskill/teleskill.h>

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "tsk_check.h"

/* the detail of the last failed call */
static const char* last_error(void) {
  static char buf[1024];
  buf[0] = 0;
  (void)tsk_last_error_message(buf, sizeof buf, NULL);
  return buf;
}

static const double Q0[7] = {0.0, -0.6, 0.0, -2.2, 0.0, 1.6, 0.785};

static void gate_contract(void) {
  tsk_operator_bounds b;
  CHECK(tsk_operator_bounds_default(NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_operator_bounds_default(&b) == TSK_OK);
  CHECK(b.stiffness[0] == 100.0 && b.stiffness[1] == 3000.0 && b.force_scale[1] == 1.0 && b.stiffness_rate == 3000.0 && b.min_interval == 0.05);
  const double k0[3] = {2000.0, 2000.0, 2000.0};
  tsk_operator_gate* g = (tsk_operator_gate*)0x1;
  CHECK(tsk_operator_gate_new(&b, NULL, 0.2, TSK_OPERATOR_MODE_AUTONOMOUS, &g) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_operator_gate_new(&b, k0, 0.2, 9, &g) == TSK_ERR_INVALID_PARAMETER);
  tsk_operator_bounds bad = b;
  bad.stiffness[0] = 5000.0; /* low above high */
  CHECK(tsk_operator_gate_new(&bad, k0, 0.2, TSK_OPERATOR_MODE_AUTONOMOUS, &g) == TSK_ERR_INVALID_PARAMETER);
  CHECK(strstr(last_error(), "ordered") != NULL);
  bad = b;
  bad.stiffness_rate = NAN;
  CHECK(tsk_operator_gate_new(&bad, k0, 0.2, TSK_OPERATOR_MODE_AUTONOMOUS, &g) == TSK_ERR_INVALID_PARAMETER);
  CHECK(g == (tsk_operator_gate*)0x1);
  CHECK(tsk_operator_gate_new(NULL, k0, 0.2, TSK_OPERATOR_MODE_AUTONOMOUS, &g) == TSK_OK);

  int32_t action = -1;
  /* in bounds: accepted, a target; the acting value moves 3000 N/m per s */
  CHECK(tsk_operator_gate_apply(g, 1, TSK_OPERATOR_STIFFNESS, 1000.0, 10.0, &action) == TSK_OK && action == TSK_OPERATOR_ACTION_SET_POINT);
  tsk_operator_state st;
  CHECK(tsk_operator_gate_state(g, &st) == TSK_OK);
  CHECK(st.stiffness[0] == 2000.0 && st.stiffness_target[2] == 1000.0 && st.last_seq == 1 && st.last_accepted == 1);
  for (int i = 0; i < 100; ++i) CHECK(tsk_operator_gate_ramp(g, 1e-3) == TSK_OK);
  CHECK(tsk_operator_gate_state(g, &st) == TSK_OK);
  CHECK(fabs(st.stiffness[1] - (2000.0 - 3000.0 * 0.1)) < 1e-9);
  for (int i = 0; i < 300; ++i) CHECK(tsk_operator_gate_ramp(g, 1e-3) == TSK_OK);
  CHECK(tsk_operator_gate_state(g, &st) == TSK_OK && st.stiffness[0] == 1000.0);
  CHECK(tsk_operator_gate_ramp(g, NAN) == TSK_OK && tsk_operator_gate_ramp(NULL, 1e-3) == TSK_ERR_NULL_POINTER);

  /* refused: out of bounds, too soon, repeated seq, unknown kind, NaN; nothing changes */
  CHECK(tsk_operator_gate_apply(g, 2, TSK_OPERATOR_STIFFNESS, 4000.0, 11.0, &action) == TSK_ERR_OPERATOR_REFUSED);
  CHECK(strstr(last_error(), "outside") != NULL && strstr(last_error(), "3000") != NULL);
  CHECK(tsk_operator_gate_apply(g, 3, TSK_OPERATOR_FORCE_SCALE, 0.5, 11.0, NULL) == TSK_OK);
  CHECK(tsk_operator_gate_apply(g, 4, TSK_OPERATOR_FORCE_SCALE, 0.6, 11.01, NULL) == TSK_ERR_OPERATOR_REFUSED);
  CHECK(strstr(last_error(), "rate limited") != NULL);
  CHECK(tsk_operator_gate_apply(g, 3, TSK_OPERATOR_FORCE_SCALE, 0.6, 12.0, NULL) == TSK_ERR_OPERATOR_REFUSED);
  CHECK(strstr(last_error(), "not newer") != NULL);
  /* a refused command numbered INT64_MAX does not block the next ones */
  CHECK(tsk_operator_gate_apply(g, INT64_MAX, 77, 1.0, 12.5, NULL) == TSK_ERR_OPERATOR_REFUSED);
  CHECK(tsk_operator_gate_apply(g, 5, 77, 1.0, 13.0, NULL) == TSK_ERR_OPERATOR_REFUSED);
  CHECK(tsk_operator_gate_apply(g, 6, TSK_OPERATOR_STIFFNESS, NAN, 14.0, NULL) == TSK_ERR_OPERATOR_REFUSED);
  CHECK(tsk_operator_gate_state(g, &st) == TSK_OK && st.stiffness_target[0] == 1000.0 && st.last_seq == 6 && st.last_accepted == 0);
  /* modes, recording and the latched stop */
  CHECK(tsk_operator_gate_apply(g, 7, TSK_OPERATOR_MODE, TSK_OPERATOR_MODE_TELEOPERATION, 15.0, &action) == TSK_OK && action == TSK_OPERATOR_ACTION_MODE);
  CHECK(tsk_operator_gate_apply(g, 8, TSK_OPERATOR_RECORD, 1.0, 16.0, &action) == TSK_OK && action == TSK_OPERATOR_ACTION_RECORD_START);
  CHECK(tsk_operator_gate_state(g, &st) == TSK_OK && st.mode == TSK_OPERATOR_MODE_TELEOPERATION && st.recording == 1);
  CHECK(tsk_operator_gate_apply(g, 9, TSK_OPERATOR_RECORD, 0.0, 17.0, &action) == TSK_OK && action == TSK_OPERATOR_ACTION_RECORD_STOP);
  /* a stop needs no newer number and is never rate limited */
  CHECK(tsk_operator_gate_apply(g, 1, TSK_OPERATOR_STOP, 0.0, 17.001, &action) == TSK_OK && action == TSK_OPERATOR_ACTION_STOP);
  CHECK(tsk_operator_gate_apply(g, 11, TSK_OPERATOR_STIFFNESS, 1500.0, 20.0, NULL) == TSK_ERR_OPERATOR_REFUSED);
  CHECK(strstr(last_error(), "compliant stop") != NULL);
  CHECK(tsk_operator_gate_state(g, &st) == TSK_OK && st.stopped == 1 && st.stiffness_target[0] == 1000.0);
  CHECK(tsk_operator_gate_state(NULL, &st) == TSK_ERR_NULL_POINTER && tsk_operator_gate_state(g, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_operator_gate_apply(NULL, 12, TSK_OPERATOR_STOP, 0.0, 21.0, NULL) == TSK_ERR_NULL_POINTER);
  tsk_operator_gate_free(g);
  tsk_operator_gate_free(NULL);
}

static void sim_state(const tsk_simulator* sim, tsk_robot_state* s) {
  double wrench[6];
  memset(s, 0, sizeof *s);
  CHECK(tsk_simulator_state(sim, s->q, s->dq, &s->time, wrench) == TSK_OK);
  CHECK(tsk_simulator_tip_pose(sim, s->O_T_EE, 16) == TSK_OK);
}

/* The steady contact force when the loop core presses 5 mm into a surface 1 cm below the
 * start, with the translational stiffness `k` set through tsk_robot_set_stiffness after the
 * start (the surface is far stiffer, so the force is about k * 5 mm). */
static double pressing(const tsk_model* m, double k) {
  tsk_simulator* probe = NULL;
  CHECK(tsk_simulator_new(m, Q0, 7, NAN, &probe) == TSK_OK);
  tsk_robot_state s;
  sim_state(probe, &s);
  const double surface = s.O_T_EE[14] - 0.01;
  tsk_simulator_free(probe);
  tsk_robot* r = NULL;
  tsk_simulator* sim = NULL;
  CHECK(tsk_robot_new(m, NULL, NULL, &r) == TSK_OK);
  CHECK(tsk_simulator_new(m, Q0, 7, surface, &sim) == TSK_OK);
  tsk_robot_output out;
  sim_state(sim, &s);
  CHECK(tsk_robot_start(r, &s) == TSK_OK);
  const double gains[6] = {k, k, k, 150.0, 150.0, 150.0};
  CHECK(tsk_robot_set_stiffness(r, gains) == TSK_OK);
  const double target[3] = {s.O_T_EE[12], s.O_T_EE[13], surface - 0.005};
  double force = 0, wrench[6];
  for (int i = 0; i < 3000; ++i) {
    sim_state(sim, &s);
    CHECK(tsk_robot_step(r, &s, &out) == TSK_OK);
    if (i == 0) CHECK(tsk_robot_set_impedance_target(r, target, out.reference_orientation) == TSK_OK);
    CHECK(tsk_simulator_step(sim, out.tau, 7) == TSK_OK);
  }
  CHECK(tsk_simulator_state(sim, s.q, s.dq, &s.time, wrench) == TSK_OK);
  force = fabs(wrench[2]);
  tsk_robot_free(r);
  tsk_simulator_free(sim);
  return force;
}

static void stiffness_reaches_the_controller(const tsk_model* m) {
  tsk_robot* r = NULL;
  CHECK(tsk_robot_new(m, NULL, NULL, &r) == TSK_OK);
  const double nan6[6] = {NAN, 1, 1, 1, 1, 1};
  const double neg6[6] = {-1, 1, 1, 1, 1, 1};
  CHECK(tsk_robot_set_stiffness(NULL, nan6) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_robot_set_stiffness(r, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_robot_set_stiffness(r, nan6) == TSK_ERR_NON_FINITE);
  CHECK(tsk_robot_set_stiffness(r, neg6) == TSK_ERR_INVALID_PARAMETER);
  tsk_robot_free(r);
  const double f2000 = pressing(m, 2000.0);
  const double f1000 = pressing(m, 1000.0);
  printf("operator: pressing 5 mm into a surface: %.3f N at 2000 N/m, %.3f N at 1000 N/m\n", f2000, f1000);
  /* two springs in series: the controller's k and the surface's (the simulator's documented
   * default, 20 kN/m), 5 mm apart at rest: F = d k kp / (k + kp) */
  tsk_simulator_config sc;
  CHECK(tsk_simulator_config_default(&sc) == TSK_OK);
  const double kp = sc.plane_stiffness;
  CHECK(kp == 2.0e4);
  CHECK(fabs(f2000 - 0.005 * 2000.0 * kp / (2000.0 + kp)) < 0.02 * f2000);
  CHECK(fabs(f1000 - 0.005 * 1000.0 * kp / (1000.0 + kp)) < 0.02 * f1000);
}

int main(void) {
  tsk_model* panda = NULL;
  CHECK(tsk_model_new_panda(&panda) == TSK_OK);
  gate_contract();
  stiffness_reaches_the_controller(panda);
  tsk_model_free(panda);
  return tsk_check_summary();
}
