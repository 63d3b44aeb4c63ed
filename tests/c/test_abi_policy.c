/* C contract of the learned-policy runtime (tsk_policy_*, tsk_policy_executor_*).
 *
 * argv[1] is a directory made by `python3 tests/python/policy_models.py abi-cases DIR` (a ctest
 * fixture): the Chapter 8 toy model (model.onnx, built with pip onnx), its spec with
 * normalisation statistics (spec.json), and cases.txt — observations and the absolute waypoints
 * computed in NumPy from onnxruntime's output. The inference through the C ABI must equal them;
 * the executor must follow accepted chunks smoothly, refuse a 20 cm jump, NaN and out-of-workspace
 * chunks, hold when the policy goes silent, and run a tsk_policy in its own thread. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "teleskill/teleskill.h"
#include "tsk_check.h"

#define IMG (64 * 64)

static char model_path[1024], spec_path[1024];

static int read_cases(const char *dir, int *k_out, int *n_out, double **pose, double **force, float **image, double **want) {
  char path[1100];
  snprintf(path, sizeof path, "%s/cases.txt", dir);
  FILE *f = fopen(path, "r");
  if (!f) return 0;
  int k = 0, n = 0;
  if (fscanf(f, "%d %d", &k, &n) != 2 || k <= 0 || k > 16 || n <= 0 || n > TSK_POLICY_MAX_STEPS) {
    fclose(f);
    return 0;
  }
  *pose = malloc(sizeof(double) * 7 * k);
  *force = malloc(sizeof(double) * 6 * k);
  *image = malloc(sizeof(float) * IMG * k);
  *want = malloc(sizeof(double) * 7 * n * k);
  int ok = 1;
  for (int c = 0; c < k && ok; ++c) {
    for (int i = 0; i < 7 && ok; ++i) ok = fscanf(f, "%lf", &(*pose)[7 * c + i]) == 1;
    for (int i = 0; i < 6 && ok; ++i) ok = fscanf(f, "%lf", &(*force)[6 * c + i]) == 1;
    for (int i = 0; i < IMG && ok; ++i) {
      double v;
      ok = fscanf(f, "%lf", &v) == 1;
      (*image)[IMG * c + i] = (float)v;
    }
    for (int i = 0; i < 7 * n && ok; ++i) ok = fscanf(f, "%lf", &(*want)[7 * n * c + i]) == 1;
  }
  fclose(f);
  *k_out = k;
  *n_out = n;
  return ok;
}

static void obs_at(tsk_policy_observation *o, double t, const double p[3], const double q[4]) {
  memset(o, 0, sizeof *o);
  o->time = t;
  memcpy(o->position, p, sizeof(double) * 3);
  memcpy(o->orientation, q, sizeof(double) * 4);
}

static void test_inference(const char *dir) {
  int k = 0, n = 0;
  double *pose = NULL, *force = NULL, *want = NULL;
  float *image = NULL;
  CHECK(read_cases(dir, &k, &n, &pose, &force, &image, &want));
  if (k == 0) return;

  tsk_policy *pol = NULL;
  CHECK(tsk_policy_load(model_path, spec_path, &pol) == TSK_OK);
  tsk_policy_info info;
  CHECK(tsk_policy_get_info(pol, &info) == TSK_OK);
  CHECK(info.steps == (size_t)n && fabs(info.rate_hz - 20.0) < 1e-12 && fabs(info.period - 0.05) < 1e-12);
  CHECK(info.image_len == IMG && info.n_inputs == 3 && info.delta == 1);

  double worst = 0.0;
  for (int c = 0; c < k; ++c) {
    tsk_policy_observation o;
    obs_at(&o, 1.0 + c, &pose[7 * c], &pose[7 * c + 3]);
    memcpy(o.wrench, &force[6 * c], sizeof(double) * 6);
    tsk_policy_action a;
    CHECK(tsk_policy_infer(pol, &o, &image[IMG * c], IMG, &a) == TSK_OK);
    CHECK(a.len == (size_t)n && fabs(a.period - 0.05) < 1e-12 && a.observation_time == 1.0 + c);
    for (int i = 0; i < n; ++i) {
      const double *w = &want[7 * n * c + 7 * i];
      for (int j = 0; j < 3; ++j) worst = fmax(worst, fabs(a.waypoints[i].position[j] - w[j]));
      /* q and −q are one rotation: compare with the sign that matches */
      double dp = 0, dm = 0;
      for (int j = 0; j < 4; ++j) {
        dp = fmax(dp, fabs(a.waypoints[i].orientation[j] - w[3 + j]));
        dm = fmax(dm, fabs(a.waypoints[i].orientation[j] + w[3 + j]));
      }
      worst = fmax(worst, fmin(dp, dm));
    }
  }
  printf("policy inference vs onnxruntime: worst %.3g over %d cases\n", worst, k);
  CHECK(worst <= 1e-5);

  /* bad input: wrong pixel count, NaN, NULLs; *out untouched on failure */
  tsk_policy_observation o;
  obs_at(&o, 0.0, pose, pose + 3);
  tsk_policy_action a;
  a.len = 12345;
  CHECK(tsk_policy_infer(pol, &o, image, IMG - 1, &a) == TSK_ERR_POLICY_INPUT);
  CHECK(a.len == 12345);
  CHECK(tsk_policy_infer(pol, &o, NULL, 0, &a) == TSK_ERR_POLICY_INPUT); /* no image source set */
  o.wrench[2] = NAN;
  CHECK(tsk_policy_infer(pol, &o, image, IMG, &a) == TSK_ERR_POLICY_INPUT);
  CHECK(tsk_policy_infer(NULL, &o, image, IMG, &a) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_policy_infer(pol, NULL, image, IMG, &a) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_policy_infer(pol, &o, NULL, 5, &a) == TSK_ERR_NULL_POINTER);
  CHECK(a.len == 12345);
  tsk_policy_free(pol);
  tsk_policy_free(NULL);

  /* unreadable, truncated or mismatched files */
  tsk_policy *bad = (tsk_policy *)0x1;
  CHECK(tsk_policy_load("/nonexistent/model.onnx", spec_path, &bad) == TSK_ERR_POLICY_MODEL);
  CHECK(bad == (tsk_policy *)0x1);
  CHECK(tsk_policy_load(model_path, model_path, &bad) == TSK_ERR_POLICY_MODEL); /* a model is not a spec */
  char trunc[1100];
  snprintf(trunc, sizeof trunc, "%s/truncated.onnx", dir);
  FILE *in = fopen(model_path, "rb"), *out = fopen(trunc, "wb");
  if (in && out) {
    char buf[700];
    size_t got = fread(buf, 1, sizeof buf, in);
    fwrite(buf, 1, got, out);
  }
  if (in) fclose(in);
  if (out) fclose(out);
  CHECK(tsk_policy_load(trunc, spec_path, &bad) == TSK_ERR_POLICY_MODEL);
  size_t len = 0;
  CHECK(tsk_last_error_message(NULL, 0, &len) == TSK_OK && len > 0);
  CHECK(tsk_policy_load(NULL, spec_path, &bad) == TSK_ERR_NULL_POINTER);
  free(pose);
  free(force);
  free(image);
  free(want);
}

/* A chunk of n waypoints along x from `from`, `step` m apart, identity-free orientation q. */
static void ramp_chunk(tsk_policy_action *a, double t_obs, int n, const double from[3], double step, const double q[4]) {
  memset(a, 0, sizeof *a);
  a->observation_time = t_obs;
  a->period = 0.05;
  a->len = (size_t)n;
  for (int i = 0; i < n; ++i) {
    a->waypoints[i].position[0] = from[0] + step * (i + 1);
    a->waypoints[i].position[1] = from[1];
    a->waypoints[i].position[2] = from[2];
    memcpy(a->waypoints[i].orientation, q, sizeof(double) * 4);
  }
}

static void test_executor(void) {
  /* 2 s at 0.2 m/s plus a chunk's 10 cm look-ahead stays inside the default workspace (x ≤ 0.9 m) */
  const double p0[3] = {0.25, 0.05, 0.40}, q0[4] = {0.0, 1.0, 0.0, 0.0};
  const double start[7] = {p0[0], p0[1], p0[2], q0[0], q0[1], q0[2], q0[3]};
  tsk_policy_executor_config cfg;
  CHECK(tsk_policy_executor_config_default(0.05, 10, &cfg) == TSK_OK);
  CHECK(cfg.buffer_mode == TSK_POLICY_ENSEMBLE && cfg.stale_periods == 3 && fabs(cfg.max_step - 0.02) < 1e-12);

  tsk_policy_executor *ex = NULL;
  tsk_policy_executor_config badc = cfg;
  badc.max_step = -1.0;
  CHECK(tsk_policy_executor_new(&badc, start, 0.0, &ex) == TSK_ERR_POLICY_CONFIG && ex == NULL);
  badc = cfg;
  badc.buffer_mode = 7;
  CHECK(tsk_policy_executor_new(&badc, start, 0.0, &ex) == TSK_ERR_INVALID_PARAMETER);
  badc = cfg;
  badc.steps = TSK_POLICY_MAX_STEPS + 1;
  CHECK(tsk_policy_executor_new(&badc, start, 0.0, &ex) == TSK_ERR_POLICY_CONFIG);
  const double bad_start[7] = {0.4, 0, 0.4, 0.5, 0.5, 0, 0};
  CHECK(tsk_policy_executor_new(&cfg, bad_start, 0.0, &ex) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_policy_executor_new(&cfg, start, 0.0, &ex) == TSK_OK && ex != NULL);

  tsk_policy_observation o;
  tsk_policy_reference r;
  const double dt = 0.001;
  /* nothing submitted: holds the start pose exactly */
  obs_at(&o, 0.0, p0, q0);
  CHECK(tsk_policy_executor_step(ex, &o, dt, &r) == TSK_OK);
  CHECK(r.status == TSK_POLICY_WAITING);
  CHECK(fabs(r.position[0] - p0[0]) < 1e-12 && fabs(r.orientation[1] - 1.0) < 1e-12);

  /* a scripted policy: every 50 ms a 10-waypoint chunk continuing a 1 cm/period ramp along x
   * (0.2 m/s) from where the previous chunk's first waypoint was; 2 s of it */
  double x = p0[0], max_dv = 0.0, prev_x = p0[0], prev_v = 0.0;
  int tick = 1;
  tsk_policy_action a;
  for (; tick <= 2000; ++tick) {
    double t = tick * dt;
    if (tick % 50 == 1) {
      double from[3] = {x, p0[1], p0[2]};
      ramp_chunk(&a, t, 10, from, 0.01, q0);
      CHECK(tsk_policy_executor_submit(ex, &a) == TSK_OK);
      x += 0.01;
    }
    obs_at(&o, t, p0, q0);
    CHECK(tsk_policy_executor_step(ex, &o, dt, &r) == TSK_OK);
    double v = (r.position[0] - prev_x) / dt;
    if (tick > 1) max_dv = fmax(max_dv, fabs(v - prev_v));
    prev_x = r.position[0];
    prev_v = v;
  }
  /* the ramp's commanded speed is 0.2 m/s: the reference moves at it, smoothly (bounded
   * per-tick velocity change: the bridge's acceleration limit × dt, with margin) */
  CHECK(r.status == TSK_POLICY_FOLLOWING);
  CHECK(fabs(r.velocity[0] - 0.2) < 0.02);
  /* the bridge's position loop (gain 4 /s) trails a ramp by v/k: 0.25 s, 5 cm at 0.2 m/s */
  CHECK(fabs(r.goal_position[0] - (p0[0] + 0.2 * 2.0)) < 0.011);
  CHECK(fabs(r.position[0] - (p0[0] + 0.2 * (2.0 - 0.25))) < 0.005);
  CHECK(max_dv < cfg.max_acceleration * dt * 1.5 + 1e-9);
  CHECK(fabs(r.position[1] - p0[1]) < 1e-9 && fabs(r.position[2] - p0[2]) < 1e-9);

  tsk_policy_counters c;
  CHECK(tsk_policy_executor_get_counters(ex, &c) == TSK_OK);
  CHECK(c.submitted == 40 && c.accepted == 40 && c.rejected_step == 0 && c.holds == 0);

  /* refusals: a 20 cm jump, a NaN, outside the workspace — counted, never followed */
  double here[3] = {r.position[0], p0[1], p0[2]};
  double goal_before = r.goal_position[0];
  ramp_chunk(&a, tick * dt, 10, here, 0.01, q0);
  a.waypoints[0].position[0] += 0.20;
  CHECK(tsk_policy_executor_check(ex, &a) == TSK_ERR_POLICY_REFUSED);
  CHECK(tsk_policy_executor_submit(ex, &a) == TSK_OK);
  obs_at(&o, tick * dt, p0, q0);
  CHECK(tsk_policy_executor_step(ex, &o, dt, &r) == TSK_OK);
  ++tick;
  ramp_chunk(&a, tick * dt, 10, here, 0.01, q0);
  a.waypoints[4].position[2] = NAN;
  CHECK(tsk_policy_executor_submit(ex, &a) == TSK_OK);
  obs_at(&o, tick * dt, p0, q0);
  CHECK(tsk_policy_executor_step(ex, &o, dt, &r) == TSK_OK);
  ++tick;
  ramp_chunk(&a, tick * dt, 10, here, 0.01, q0);
  for (int i = 0; i < 10; ++i) a.waypoints[i].position[2] = -0.5;
  CHECK(tsk_policy_executor_submit(ex, &a) == TSK_OK);
  CHECK(tsk_policy_executor_step(ex, &o, dt, &r) == TSK_OK);
  CHECK(tsk_policy_executor_get_counters(ex, &c) == TSK_OK);
  CHECK(c.rejected_step == 1 && c.rejected_non_finite == 1 && c.rejected_workspace == 1 && c.accepted == 40);
  CHECK(r.goal_position[0] <= goal_before + 0.03); /* the goal never went towards the jump */

  /* the policy goes silent: hold after stale_periods (3) periods, without a jump */
  double last = r.position[0];
  double biggest = 0.0, most_back = 0.0;
  for (int i = 0; i < 1000; ++i, ++tick) {
    obs_at(&o, tick * dt, p0, q0);
    CHECK(tsk_policy_executor_step(ex, &o, dt, &r) == TSK_OK);
    biggest = fmax(biggest, fabs(r.position[0] - last));
    most_back = fmin(most_back, r.velocity[0]);
    last = r.position[0];
  }
  CHECK(r.status == TSK_POLICY_HOLDING);
  CHECK(tsk_policy_executor_get_counters(ex, &c) == TSK_OK);
  CHECK(c.holds == 1 && c.hold_ticks > 200);
  CHECK(biggest < 0.2 * dt * 1.2);            /* never faster than the ramp was moving */
  /* comes to rest near the stopping point: the bridge's position loop settles with a small
   * return (measured −22 mm/s at worst, 1.2 mm/s left after 1 s) */
  CHECK(fabs(r.velocity[0]) < 3e-3);
  CHECK(most_back > -0.03);

  /* bad tick input changes nothing */
  o.q[3] = NAN;
  CHECK(tsk_policy_executor_step(ex, &o, dt, &r) == TSK_ERR_NON_FINITE);
  o.q[3] = 0.0;
  CHECK(tsk_policy_executor_step(ex, &o, 0.0, &r) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_policy_executor_step(NULL, &o, dt, &r) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_policy_executor_submit(ex, NULL) == TSK_ERR_NULL_POINTER);
  tsk_policy_executor_free(ex);
  tsk_policy_executor_free(NULL);
}

static int32_t grey_frame(void *user, const tsk_policy_observation *obs, float *pixels, size_t n) {
  int *calls = (int *)user;
  (void)obs;
  for (size_t i = 0; i < n; ++i) pixels[i] = 0.4f;
  ++*calls;
  return 1;
}

static void sleep_ms(int ms) {
  struct timespec ts = {ms / 1000, (long)(ms % 1000) * 1000000L};
  nanosleep(&ts, NULL);
}

static void test_policy_thread(void) {
  const double p0[3] = {0.40, 0.0, 0.40}, q0[4] = {0.0, 1.0, 0.0, 0.0};
  const double start[7] = {p0[0], p0[1], p0[2], q0[0], q0[1], q0[2], q0[3]};
  tsk_policy *pol = NULL;
  CHECK(tsk_policy_load(model_path, spec_path, &pol) == TSK_OK);
  int calls = 0;
  CHECK(tsk_policy_set_image_callback(pol, grey_frame, &calls) == TSK_OK);

  tsk_policy_executor_config cfg;
  CHECK(tsk_policy_executor_config_default(0.1, 10, &cfg) == TSK_OK);
  tsk_policy_executor *ex = NULL;
  CHECK(tsk_policy_executor_new(&cfg, start, 0.0, &ex) == TSK_OK);
  CHECK(tsk_policy_executor_start(ex, &pol) == TSK_ERR_POLICY_CONFIG); /* 20 Hz policy, 10 Hz executor */
  CHECK(pol != NULL);
  tsk_policy_executor_free(ex);

  CHECK(tsk_policy_executor_config_default(0.05, 10, &cfg) == TSK_OK);
  CHECK(tsk_policy_executor_new(&cfg, start, 0.0, &ex) == TSK_OK);
  CHECK(tsk_policy_executor_start(ex, &pol) == TSK_OK);
  CHECK(pol == NULL); /* moved into the executor */
  tsk_policy *again = NULL;
  CHECK(tsk_policy_load(model_path, spec_path, &again) == TSK_OK);
  CHECK(tsk_policy_executor_start(ex, &again) == TSK_ERR_POLICY_BUSY);
  tsk_policy_free(again);
  tsk_policy_action a;
  ramp_chunk(&a, 0.0, 10, p0, 0.001, q0);
  CHECK(tsk_policy_executor_submit(ex, &a) == TSK_ERR_POLICY_BUSY);

  /* 0.2 s of loop ticks hand over observations at t = 0, 0.05, 0.1, 0.15; wait (wall clock)
   * for the thread to answer each */
  tsk_policy_observation o;
  tsk_policy_reference r;
  tsk_policy_counters c;
  for (int tick = 0; tick < 200; ++tick) {
    obs_at(&o, tick * 0.001, p0, q0);
    CHECK(tsk_policy_executor_step(ex, &o, 0.001, &r) == TSK_OK);
    if (tick % 50 == 0) {
      for (int w = 0; w < 30000; ++w) {
        tsk_policy_executor_get_counters(ex, &c);
        if (c.answered >= c.observations) break;
        sleep_ms(1);
      }
    }
  }
  CHECK(tsk_policy_executor_get_counters(ex, &c) == TSK_OK);
  printf("policy thread: %llu observations, %llu answered, %llu published, %llu errors, mean %.3g s\n",
         (unsigned long long)c.observations, (unsigned long long)c.answered, (unsigned long long)c.published,
         (unsigned long long)c.policy_errors, c.inference_mean);
  CHECK(c.observations == 4);
  CHECK(c.answered == 4 && c.published == 4 && c.policy_errors == 0);
  CHECK(calls == 4);
  CHECK(c.inference_mean > 0.0 && c.inference_max >= c.inference_mean);
  /* every published chunk reached the bounds check (accepted or refused, never lost) */
  CHECK(c.accepted + c.rejected_step + c.rejected_non_finite + c.rejected_workspace >= 3);
  tsk_policy_executor_free(ex); /* joins the thread */
}

int main(int argc, char **argv) {
  if (argc < 2) {
    fprintf(stderr, "usage: %s DIR (made by policy_models.py abi-cases DIR)\n", argv[0]);
    return 2;
  }
  snprintf(model_path, sizeof model_path, "%s/model.onnx", argv[1]);
  snprintf(spec_path, sizeof spec_path, "%s/spec.json", argv[1]);
  test_inference(argv[1]);
  test_executor();
  test_policy_thread();
  return tsk_check_summary();
}
