/* C ABI contract test, realistic plant (tsk_plant): the issue-14 settings, validation with the
 * documented statuses (outputs untouched), reproducibility from the seed, and the sensing
 * against the truth the plant exposes: quantised encoders within half a count of the true q,
 * the true friction within the configured range, an external 10 N read back through the F/T
 * pipeline, and the default controller holding the mismatched arm with friction and delay. */
#include <teleskill/teleskill.h>

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "tsk_check.h"

static const double READY[7] = {0.0, -0.78539816339744830962, 0.0, -2.35619449019234492885, 0.0, 1.57079632679489661923, 0.78539816339744830962};

static void config_checks(const tsk_model* panda) {
  tsk_plant_config c;
  CHECK(tsk_plant_config_realistic(7, &c) == TSK_OK);
  CHECK(c.seed == 7 && c.mass_error == 0.1 && c.com_error == 0.005);
  CHECK(c.coulomb_min == 0.3 && c.coulomb_max == 0.8 && c.viscous == 0.1);
  CHECK(c.delay_cycles == 1 && c.encoder_resolution == 2e-5 && c.ft_force_noise == 0.3 && c.firmware_gravity);
  CHECK(tsk_plant_config_realistic(7, NULL) == TSK_ERR_NULL_POINTER);
  tsk_plant_config ideal;
  CHECK(tsk_plant_config_ideal(&ideal) == TSK_OK);
  CHECK(ideal.mass_error == 0.0 && ideal.delay_cycles == 0 && ideal.coulomb_max == 0.0 && isinf(ideal.velocity_cutoff_hz));

  tsk_plant* p = (tsk_plant*)0x1;
  char msg[256];
  tsk_plant_config bad = c;
  bad.delay_cycles = 9;
  CHECK(tsk_plant_new(panda, NULL, &bad, READY, 7, &p) == TSK_ERR_CONFIG);
  CHECK(tsk_last_error_message(msg, sizeof msg, NULL) == TSK_OK && strstr(msg, "delay_cycles") != NULL);
  bad = c;
  bad.mass_error = 0.95;
  CHECK(tsk_plant_new(panda, NULL, &bad, READY, 7, &p) == TSK_ERR_CONFIG);
  bad = c;
  bad.coulomb_max = 0.1; /* below coulomb_min */
  CHECK(tsk_plant_new(panda, NULL, &bad, READY, 7, &p) == TSK_ERR_CONFIG);
  CHECK(tsk_last_error_message(msg, sizeof msg, NULL) == TSK_OK && strstr(msg, "coulomb_max") != NULL);
  bad = c;
  bad.ft_force_noise = NAN;
  CHECK(tsk_plant_new(panda, NULL, &bad, READY, 7, &p) == TSK_ERR_CONFIG);
  CHECK(tsk_plant_new(panda, NULL, &c, READY, 6, &p) == TSK_ERR_SIZE_MISMATCH);
  double q_nan[7];
  memcpy(q_nan, READY, sizeof q_nan);
  q_nan[3] = NAN;
  CHECK(tsk_plant_new(panda, NULL, &c, q_nan, 7, &p) == TSK_ERR_NON_FINITE);
  CHECK(tsk_plant_new(NULL, NULL, &c, READY, 7, &p) == TSK_ERR_NULL_POINTER);
  tsk_simulator_config sim;
  CHECK(tsk_simulator_config_default(&sim) == TSK_OK);
  sim.dt = -1.0;
  CHECK(tsk_plant_new(panda, &sim, &c, READY, 7, &p) == TSK_ERR_CONFIG);
  CHECK(p == (tsk_plant*)0x1);
  tsk_plant_free(NULL);
}

/* Same seed, same plant and noise: identical measured state after 200 zero-torque cycles. */
static void reproducible(const tsk_model* panda) {
  tsk_plant *a = NULL, *b = NULL, *c = NULL;
  tsk_plant_config ca, cc;
  CHECK(tsk_plant_config_realistic(3, &ca) == TSK_OK);
  CHECK(tsk_plant_config_realistic(4, &cc) == TSK_OK);
  CHECK(tsk_plant_new(panda, NULL, &ca, READY, 7, &a) == TSK_OK);
  CHECK(tsk_plant_new(panda, NULL, &ca, READY, 7, &b) == TSK_OK);
  CHECK(tsk_plant_new(panda, NULL, &cc, READY, 7, &c) == TSK_OK);
  const double zero[7] = {0};
  for (int k = 0; k < 200; ++k) {
    CHECK(tsk_plant_step(a, zero, 7) == TSK_OK);
    CHECK(tsk_plant_step(b, zero, 7) == TSK_OK);
    CHECK(tsk_plant_step(c, zero, 7) == TSK_OK);
  }
  double qa[7], qb[7], qc[7], wa[6], wb[6];
  CHECK(tsk_plant_measured(a, qa, NULL, wa, NULL) == TSK_OK);
  CHECK(tsk_plant_measured(b, qb, NULL, wb, NULL) == TSK_OK);
  CHECK(tsk_plant_measured(c, qc, NULL, NULL, NULL) == TSK_OK);
  CHECK(memcmp(qa, qb, sizeof qa) == 0 && memcmp(wa, wb, sizeof wa) == 0);
  CHECK(memcmp(qa, qc, sizeof qa) != 0);
  CHECK(tsk_plant_step(a, zero, 6) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_plant_step(NULL, zero, 7) == TSK_ERR_NULL_POINTER);
  tsk_plant_config back;
  CHECK(tsk_plant_config_get(a, &back) == TSK_OK && back.seed == 3 && back.delay_cycles == 1);
  tsk_plant_free(a);
  tsk_plant_free(b);
  tsk_plant_free(c);
}

/* The default controller holds the realistic plant at READY for 1.5 s; sensing vs truth. */
static void closed_loop(const tsk_model* panda) {
  tsk_plant* p = NULL;
  CHECK(tsk_plant_new(panda, NULL, NULL, READY, 7, &p) == TSK_OK);
  double coulomb[7], viscous[7];
  CHECK(tsk_plant_friction(p, coulomb, viscous, NULL) == TSK_OK);
  for (int i = 0; i < 7; ++i) CHECK(coulomb[i] >= 0.3 && coulomb[i] <= 0.8 && viscous[i] == 0.1);
  tsk_controller* c = NULL;
  CHECK(tsk_controller_new_panda(panda, &c) == TSK_OK);
  double t0[16];
  CHECK(tsk_plant_tip_pose(p, t0, 16) == TSK_OK);
  CHECK(tsk_plant_tip_pose(p, t0, 15) == TSK_ERR_SIZE_MISMATCH);
  tsk_control_input in;
  memset(&in, 0, sizeof in);
  tsk_control_output out;
  double q[7], dq[7], w[6], time = 0.0, qt[7];
  CHECK(tsk_plant_measured(p, q, dq, w, &time) == TSK_OK);
  memcpy(in.q, q, sizeof q);
  memcpy(in.target_position, &t0[12], 3 * sizeof(double));
  in.target_orientation[0] = 1.0;
  CHECK(tsk_controller_step(c, &in, &out) == TSK_OK); /* the tip orientation, from the output */
  memcpy(in.target_orientation, out.orientation, sizeof out.orientation);
  const double f_ext[6] = {0, 0, 10.0, 0, 0, 0};
  CHECK(tsk_plant_set_external_wrench(p, f_ext, 6) == TSK_OK);
  const double f_bad[6] = {0, 0, NAN, 0, 0, 0};
  CHECK(tsk_plant_set_external_wrench(p, f_bad, 6) == TSK_ERR_NON_FINITE);
  double fz = 0.0, max_quant = 0.0, max_tau = 0.0;
  int n_fz = 0;
  for (int k = 0; k < 1500; ++k) {
    CHECK(tsk_plant_measured(p, q, dq, w, &time) == TSK_OK);
    memcpy(in.q, q, sizeof q);
    memcpy(in.dq, dq, sizeof dq);
    memcpy(in.wrench_ext, w, sizeof w);
    in.time = time;
    in.target_time = time;
    CHECK(tsk_controller_step(c, &in, &out) == TSK_OK);
    for (int i = 0; i < 7; ++i) max_tau = fmax(max_tau, fabs(out.tau[i]));
    CHECK(tsk_plant_step(p, out.tau, 7) == TSK_OK);
    CHECK(tsk_plant_true_state(p, qt, NULL, NULL, NULL) == TSK_OK);
    CHECK(tsk_plant_measured(p, q, NULL, NULL, NULL) == TSK_OK);
    for (int i = 0; i < 7; ++i) max_quant = fmax(max_quant, fabs(q[i] - qt[i]));
    if (k >= 500) {
      fz += w[2];
      ++n_fz;
    }
  }
  fz /= n_fz;
  double t1[16];
  CHECK(tsk_plant_tip_pose(p, t1, 16) == TSK_OK);
  double drift = sqrt(pow(t1[12] - t0[12], 2) + pow(t1[13] - t0[13], 2) + pow(t1[14] - t0[14], 2));
  printf("plant hold: drift %.3f mm under a 10 N push, F/T mean %.3f N, max |q_meas - q| %.2e rad, max |tau| %.2f\n", drift * 1e3, fz, max_quant, max_tau);
  CHECK(max_quant <= 1e-5 + 1e-12);
  CHECK(fabs(fz - 10.0) < 0.3);
  CHECK(drift < 0.01); /* 10 N on the default 1000 N/m-ish stiffness deflects, but it holds */
  CHECK(isfinite(max_tau) && max_tau < 87.0);
  tsk_controller_free(c);
  tsk_plant_free(p);
}

int main(void) {
  tsk_model* panda = NULL;
  CHECK(tsk_model_new_panda(&panda) == TSK_OK);
  config_checks(panda);
  reproducible(panda);
  closed_loop(panda);
  tsk_model_free(panda);
  return tsk_check_summary();
}
