/* C ABI contract test, guarded approach and contact transitions (issue 14): the contact
 * settings (defaults, validation, round trip), a zero-initialised input holding the start pose,
 * a free-space switch to a 10 N hybrid press 2 cm above a plane of the built-in simulator (the
 * approach, the impact and the steady force are read from the simulator's contact wrench — the
 * plant's truth, not the controller's), the contact stop with its cause, and the read-back of
 * the controller's effective model. */
#include <teleskill/teleskill.h>

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "tsk_check.h"

static const double READY[7] = {0.0, -0.78539816339744830962, 0.0, -2.35619449019234492885, 0.0, 1.57079632679489661923, 0.78539816339744830962};

static void config_checks(const tsk_model* panda) {
  tsk_contact_config cfg;
  CHECK(tsk_contact_config_default(NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_contact_config_default(&cfg) == TSK_OK);
  CHECK(cfg.guarded_approach != 0 && cfg.approach_speed == 0.02 && cfg.detect_force == 1.5);
  CHECK(cfg.on_loss == TSK_CONTACT_LOSS_REAPPROACH);
  tsk_controller* c = NULL;
  CHECK(tsk_controller_new_panda(panda, &c) == TSK_OK);
  tsk_contact_config bad = cfg;
  bad.approach_speed = -1.0;
  char msg[256];
  CHECK(tsk_controller_set_contact_config(c, &bad) == TSK_ERR_CONFIG);
  CHECK(tsk_last_error_message(msg, sizeof msg, NULL) == TSK_OK && strstr(msg, "contact.approach_speed") != NULL);
  bad = cfg;
  bad.on_loss = 7;
  CHECK(tsk_controller_set_contact_config(c, &bad) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_controller_set_contact_config(NULL, &cfg) == TSK_ERR_NULL_POINTER);
  tsk_contact_config mine = cfg, back;
  mine.approach_speed = 0.03;
  mine.on_loss = TSK_CONTACT_LOSS_HOLD;
  CHECK(tsk_controller_set_contact_config(c, &mine) == TSK_OK);
  CHECK(tsk_controller_contact_config_get(c, &back) == TSK_OK);
  CHECK(back.approach_speed == 0.03 && back.on_loss == TSK_CONTACT_LOSS_HOLD);
  double cov[36] = {0};
  CHECK(tsk_controller_set_wrench_covariance(c, cov, 35) == TSK_ERR_SIZE_MISMATCH);
  cov[0] = NAN;
  CHECK(tsk_controller_set_wrench_covariance(c, cov, 36) == TSK_ERR_NON_FINITE);
  tsk_contact_status st;
  CHECK(tsk_controller_contact_status(c, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_controller_contact_status(c, &st) == TSK_OK && st.state == TSK_CONTACT_FREE && st.stop_cause == TSK_STOP_CAUSE_NONE);
  tsk_controller_free(c);
}

/* Steps controller and simulator once with `in` (state copied from the simulator). Returns the
   plant's contact force along +z [N] and checks the per-cycle output bounds. */
static double tick(tsk_controller* c, tsk_simulator* s, tsk_control_input* in, tsk_control_output* out, double* last_tau) {
  double w[6];
  CHECK(tsk_simulator_state(s, in->q, in->dq, &in->time, w) == TSK_OK);
  memcpy(in->wrench_ext, w, sizeof w);
  CHECK(tsk_controller_step(c, in, out) == TSK_OK);
  for (int i = 0; i < 7; ++i) {
    if (!(isfinite(out->tau[i]) && fabs(out->tau[i] - last_tau[i]) <= 0.9 + 1e-9)) {
      CHECK(0);
      break;
    }
  }
  memcpy(last_tau, out->tau, sizeof out->tau);
  CHECK(tsk_simulator_step(s, out->tau, 7) == TSK_OK);
  CHECK(tsk_simulator_state(s, in->q, in->dq, &in->time, w) == TSK_OK);
  return w[2];
}

static void press_checks(const tsk_model* panda) {
  tsk_controller* c = NULL;
  CHECK(tsk_controller_new_panda(panda, &c) == TSK_OK);
  tsk_simulator_config sc;
  CHECK(tsk_simulator_config_default(&sc) == TSK_OK);
  tsk_simulator* probe = NULL;
  CHECK(tsk_simulator_new(panda, READY, 7, NAN, &probe) == TSK_OK);
  double t0[16];
  CHECK(tsk_simulator_tip_pose(probe, t0, 16) == TSK_OK);
  tsk_simulator_free(probe);
  sc.has_plane = 1;
  sc.plane_point[2] = t0[14] - 0.02; /* 2 cm below the tip */
  tsk_simulator* s = NULL;
  CHECK(tsk_simulator_new_with_config(panda, &sc, READY, 7, &s) == TSK_OK);

  /* a zero-initialised input: no target (the base origin) holds the start pose */
  tsk_control_input in;
  memset(&in, 0, sizeof in);
  tsk_control_output out;
  double last_tau[7] = {0}, t[16];
  double drift = 0.0;
  for (int k = 0; k < 300; ++k) {
    in.target_time = in.time;
    tick(c, s, &in, &out, last_tau);
    CHECK(tsk_simulator_tip_pose(s, t, 16) == TSK_OK);
    double d = sqrt(pow(t[12] - t0[12], 2) + pow(t[13] - t0[13], 2) + pow(t[14] - t0[14], 2));
    if (d > drift) drift = d;
  }
  printf("zero-initialised input: max tip drift %.3f mm (status %d)\n", drift * 1e3, out.status);
  CHECK(drift < 0.5e-3);
  CHECK(out.status == TSK_CTRL_WORKING);

  /* switch to hybrid with 10 N down (z force-controlled by default) while 2 cm above the plane */
  memcpy(in.target_position, out.position, sizeof out.position);
  memcpy(in.target_orientation, out.orientation, sizeof out.orientation);
  in.mode = TSK_MODE_HYBRID;
  in.desired_wrench[2] = -10.0;
  tsk_contact_status st;
  int approached = 0, contact_at = -1;
  double peak = 0.0, tail = 0.0, tail_max = 0.0;
  const int n = 4000;
  for (int k = 0; k < n; ++k) {
    in.target_time = in.time;
    double f = tick(c, s, &in, &out, last_tau);
    CHECK(tsk_controller_contact_status(c, &st) == TSK_OK);
    if (st.state == TSK_CONTACT_APPROACHING) approached = 1;
    if (contact_at < 0 && st.state == TSK_CONTACT_IN_CONTACT) contact_at = k;
    if (f > peak) peak = f;
    if (k >= n - 1000) {
      tail += fabs(f - 10.0) / 1000.0;
      if (fabs(f - 10.0) > tail_max) tail_max = fabs(f - 10.0);
    }
  }
  printf("press: contact after %d ms, impact peak %.2f N, steady mean error %.3f N, max %.3f N, contacts %llu\n", contact_at, peak, tail, tail_max,
         (unsigned long long)st.contacts);
  CHECK(approached);
  /* 2 cm at ≤ 20 mm/s takes at least one second */
  CHECK(contact_at >= 950);
  CHECK(peak < 15.0);
  CHECK(tail < 0.5 && tail_max < 1.5);
  CHECK(st.state == TSK_CONTACT_IN_CONTACT && st.contacts == 1 && st.losses == 0);
  CHECK(fabs(st.force - 10.0) < 1.0 && st.ramp == 1.0);

  /* the contact stop: an 80 N push from outside latches it, names it, and releases the press */
  double push[6] = {0, 0, 0, 0, 0, 0};
  push[0] = 80.0;
  CHECK(tsk_simulator_set_external_wrench(s, push, 6) == TSK_OK);
  tick(c, s, &in, &out, last_tau);
  push[0] = 0.0;
  CHECK(tsk_simulator_set_external_wrench(s, push, 6) == TSK_OK);
  double f_end = 0.0;
  for (int k = 0; k < 800; ++k) {
    in.target_time = in.time;
    f_end = tick(c, s, &in, &out, last_tau);
  }
  CHECK(tsk_controller_contact_status(c, &st) == TSK_OK);
  printf("contact stop: cause %d, value %.1f N, status %d, plane force after release %.2f N\n", st.stop_cause, st.stop_value, out.status, f_end);
  CHECK(st.stop_cause == TSK_STOP_CAUSE_CONTACT_FORCE);
  CHECK(st.stop_value > 79.0 && st.stop_value < 82.0);
  CHECK(out.status == TSK_CTRL_STOPPED);
  CHECK(f_end < 2.0);
  CHECK(tsk_controller_reset(c) == TSK_OK);
  CHECK(tsk_controller_contact_status(c, &st) == TSK_OK && st.stop_cause == TSK_STOP_CAUSE_NONE);
  tsk_simulator_free(s);
  tsk_controller_free(c);
}

static void model_checks(const tsk_model* panda) {
  tsk_controller* c = NULL;
  CHECK(tsk_controller_new_panda(panda, &c) == TSK_OK);
  tsk_control_input in;
  memset(&in, 0, sizeof in);
  memcpy(in.q, READY, sizeof READY);
  tsk_control_output out;
  CHECK(tsk_controller_step(c, &in, &out) == TSK_OK);
  double m = -1.0, com[3], g0[7], g1[7];
  CHECK(tsk_controller_effective_model(NULL, &m, com, g0) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_controller_effective_model(c, &m, com, g0) == TSK_OK && m == 0.0);
  const double load_com[3] = {0.0, 0.0, 0.1}, inertia[9] = {0};
  CHECK(tsk_controller_set_load(c, 2.0, load_com, inertia) == TSK_OK);
  CHECK(tsk_controller_step(c, &in, &out) == TSK_OK);
  CHECK(tsk_controller_effective_model(c, &m, com, g1) == TSK_OK && m == 2.0 && com[2] == 0.1);
  CHECK(tsk_controller_effective_model(c, NULL, NULL, NULL) == TSK_OK);
  /* truth: the same load on a tsk_dynamics model gives the same g(q) */
  tsk_model* loaded = NULL;
  CHECK(tsk_model_new_panda(&loaded) == TSK_OK);
  CHECK(tsk_model_set_load(loaded, 2.0, load_com, inertia) == TSK_OK);
  tsk_dynamics* d = NULL;
  CHECK(tsk_dynamics_new(loaded, &d) == TSK_OK);
  const double zero[7] = {0};
  CHECK(tsk_dynamics_pipeline(d, loaded, READY, 7, zero, 7) == TSK_OK);
  double g_truth[7];
  CHECK(tsk_dynamics_get(d, TSK_GRAVITY_TORQUE, TSK_COLUMN_MAJOR, g_truth, 7) == TSK_OK);
  double diff = 0.0, change = 0.0;
  for (int i = 0; i < 7; ++i) {
    diff = fmax(diff, fabs(g1[i] - g_truth[i]));
    change = fmax(change, fabs(g1[i] - g0[i]));
  }
  printf("effective model: 2 kg load changes g(q) by up to %.2f N·m; read-back vs dynamics %.1e\n", change, diff);
  CHECK(change > 1.0 && diff < 1e-9);
  tsk_dynamics_free(d);
  tsk_model_free(loaded);
  tsk_controller_free(c);
}

int main(void) {
  tsk_model* panda = NULL;
  CHECK(tsk_model_new_panda(&panda) == TSK_OK);
  config_checks(panda);
  press_checks(panda);
  model_checks(panda);
  tsk_model_free(panda);
  return tsk_check_summary();
}
