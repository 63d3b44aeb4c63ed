/* 02_impedance (C): the built-in Panda in the built-in simulator, held by the Cartesian
 * impedance controller while its target moves 10 cm along x with a 2 s minimum-jerk profile;
 * prints the tracking error. Same scenario as 02_impedance.cpp, .py and .rs. */
#include <teleskill/teleskill.h>

#include <math.h>
#include <stdio.h>
#include <string.h>

static double min_jerk(double s) { /* s in [0, 1] */
  if (s <= 0) return 0;
  if (s >= 1) return 1;
  return s * s * s * (10 - 15 * s + 6 * s * s);
}

int main(void) {
  const double q0[7] = {0.0, -0.785398163397448, 0.0, -2.356194490192345, 0.0, 1.570796326794897, 0.785398163397448};
  tsk_model* model = NULL;
  tsk_controller* ctrl = NULL;
  tsk_simulator* sim = NULL;
  tsk_status s = tsk_model_new_panda(&model);
  if (s == TSK_OK) s = tsk_controller_new_panda(model, &ctrl);
  if (s == TSK_OK) s = tsk_simulator_new(model, q0, 7, NAN, &sim);
  if (s != TSK_OK) {
    fprintf(stderr, "teleskill: %s\n", tsk_status_str(s));
    return 1;
  }
  tsk_control_input in;
  tsk_control_output out;
  memset(&in, 0, sizeof in);
  /* first step at rest to read the start pose */
  tsk_simulator_state(sim, in.q, in.dq, &in.time, in.wrench_ext);
  in.target_orientation[0] = 1.0;
  tsk_controller_step(ctrl, &in, &out);
  double start[3], quat[4];
  memcpy(start, out.position, sizeof start);
  memcpy(quat, out.orientation, sizeof quat);
  double worst = 0.0;
  for (int k = 0; k < 3000; ++k) {
    tsk_simulator_state(sim, in.q, in.dq, &in.time, in.wrench_ext);
    memcpy(in.target_position, start, sizeof start);
    memcpy(in.target_orientation, quat, sizeof quat);
    in.target_position[0] += 0.10 * min_jerk(in.time / 2.0);
    in.target_time = in.time;
    if (tsk_controller_step(ctrl, &in, &out) != TSK_OK || out.status != 0) {
      fprintf(stderr, "controller status %d\n", out.status);
      return 1;
    }
    if (k > 2500) worst = fmax(worst, fabs(out.pose_error[0]));
    tsk_simulator_step(sim, out.tau, 7);
  }
  printf("moved %.4f m along x; settled |error| %.2e m\n", out.position[0] - start[0], worst);
  tsk_simulator_free(sim);
  tsk_controller_free(ctrl);
  tsk_model_free(model);
  return worst < 2e-3 ? 0 : 1;
}
