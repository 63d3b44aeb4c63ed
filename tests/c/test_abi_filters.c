/* C ABI contract test of the filter exports: Butterworth biquad, moving average, reference
 * smoothing, Savitzky–Golay, F/T Kalman configuration and diagnostics, wrench pipeline,
 * O_F_ext_hat_K front-end, tool identification and the study/perception metrics. Every export
 * gets bad inputs (NULL, wrong lengths, NaN, out-of-range parameters) that must return the
 * documented status with outputs untouched, and good inputs whose values are checked against
 * scipy, closed forms or an independent computation in this file. Runs under valgrind. */
#include <teleskill/teleskill.h>

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "tsk_check.h"

#define PI 3.14159265358979323846
#define NEAR(a, b, tol) (fabs((a) - (b)) <= (tol))

static int all_equal(const double* a, double v, size_t n) {
  for (size_t i = 0; i < n; ++i)
    if (a[i] != v) return 0;
  return 1;
}

/* Column-major 4x4 pose from a 3x3 rotation given row by row, and a translation. */
static void pose_from(const double r[9], const double p[3], double m[16]) {
  for (int row = 0; row < 3; ++row)
    for (int col = 0; col < 3; ++col) m[4 * col + row] = r[3 * row + col];
  m[3] = m[7] = m[11] = 0.0;
  m[12] = p[0];
  m[13] = p[1];
  m[14] = p[2];
  m[15] = 1.0;
}

/* R = Rz(c)·Ry(b)·Rx(a), row by row. */
static void rotation_zyx(double a, double b, double c, double r[9]) {
  const double ca = cos(a), sa = sin(a), cb = cos(b), sb = sin(b), cc = cos(c), sc = sin(c);
  const double m[9] = {cc * cb, cc * sb * sa - sc * ca, cc * sb * ca + sc * sa, sc * cb, sc * sb * sa + cc * ca,
                       sc * sb * ca - cc * sa, -sb, cb * sa, cb * ca};
  memcpy(r, m, sizeof m);
}

static void mat_t_vec(const double r[9], const double v[3], double out[3]) { /* Rᵀ v */
  for (int i = 0; i < 3; ++i) out[i] = r[i] * v[0] + r[3 + i] * v[1] + r[6 + i] * v[2];
}

static void mat_vec(const double r[9], const double v[3], double out[3]) {
  for (int i = 0; i < 3; ++i) out[i] = r[3 * i] * v[0] + r[3 * i + 1] * v[1] + r[3 * i + 2] * v[2];
}

static void cross(const double a[3], const double b[3], double out[3]) {
  out[0] = a[1] * b[2] - a[2] * b[1];
  out[1] = a[2] * b[0] - a[0] * b[2];
  out[2] = a[0] * b[1] - a[1] * b[0];
}

/* Raw reading of a sensor at the flange carrying `mass` at `com` (sensor frame) with `bias`, at
 * sensor orientation r (row by row), plus a contact force `contact_s` at the sensor origin. */
static void synthetic_reading(const double r[9], double mass, const double com[3], const double bias[6], const double contact_s[3], double raw[6]) {
  const double g[3] = {0.0, 0.0, -9.81};
  double gs[3], f[3], t[3];
  mat_t_vec(r, g, gs);
  for (int i = 0; i < 3; ++i) f[i] = mass * gs[i];
  cross(com, f, t);
  for (int i = 0; i < 3; ++i) {
    raw[i] = f[i] + bias[i] + contact_s[i];
    raw[3 + i] = t[i] + bias[3 + i];
  }
}

static void test_biquad(void) {
  const double b_scipy[3] = {0.02008336556421123, 0.04016673112842246, 0.02008336556421123};
  const double a_scipy[3] = {1.0, -1.5610180758007182, 0.6413515380575631};
  const double impulse_scipy[6] = {0.02008336556421123, 0.07151722779706988, 0.11884255349261573,
                                   0.13964769013102304, 0.14177271406916722, 0.13174650846557923};
  tsk_biquad* f = (tsk_biquad*)0x1;
  CHECK(tsk_biquad_new_butterworth(1e-3, 50.0, TSK_BIQUAD_INIT_ZERO, 2, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_biquad_new_butterworth(1e-3, 500.0, TSK_BIQUAD_INIT_ZERO, 2, &f) == TSK_ERR_FILTER_CONFIG); /* at Nyquist */
  CHECK(tsk_biquad_new_butterworth(1e-3, 0.0, TSK_BIQUAD_INIT_ZERO, 2, &f) == TSK_ERR_FILTER_CONFIG);
  CHECK(tsk_biquad_new_butterworth(NAN, 50.0, TSK_BIQUAD_INIT_ZERO, 2, &f) == TSK_ERR_NON_FINITE);
  CHECK(tsk_biquad_new_butterworth(1e-3, 50.0, 7, 2, &f) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_biquad_new_butterworth(1e-3, 50.0, TSK_BIQUAD_INIT_ZERO, 0, &f) == TSK_ERR_FILTER_CONFIG);
  CHECK(tsk_biquad_new_butterworth(1e-3, 50.0, TSK_BIQUAD_INIT_ZERO, TSK_FILTER_MAX_CHANNELS + 1, &f) == TSK_ERR_FILTER_CONFIG);
  char msg[256];
  CHECK(tsk_last_error_message(msg, sizeof msg, NULL) == TSK_OK && strstr(msg, "channels") != NULL);
  const double a_bad[3] = {2.0, 0.1, 0.1}, a_nan[3] = {1.0, NAN, 0.0};
  CHECK(tsk_biquad_new(b_scipy, a_bad, TSK_BIQUAD_INIT_ZERO, 1, &f) == TSK_ERR_FILTER_CONFIG);
  CHECK(tsk_biquad_new(b_scipy, a_nan, TSK_BIQUAD_INIT_ZERO, 1, &f) == TSK_ERR_NON_FINITE);
  CHECK(tsk_biquad_new(NULL, a_scipy, TSK_BIQUAD_INIT_ZERO, 1, &f) == TSK_ERR_NULL_POINTER);
  CHECK(f == (tsk_biquad*)0x1); /* untouched on failure */

  /* Butterworth design equals scipy butter(2, 50/500). */
  CHECK(tsk_biquad_new_butterworth(1e-3, 50.0, TSK_BIQUAD_INIT_ZERO, 2, &f) == TSK_OK);
  double b[3], a[3];
  CHECK(tsk_biquad_coefficients(f, b, a) == TSK_OK);
  for (int i = 0; i < 3; ++i) CHECK(NEAR(b[i], b_scipy[i], 1e-15) && NEAR(a[i], a_scipy[i], 1e-15));
  CHECK(tsk_biquad_coefficients(NULL, b, a) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_biquad_coefficients(f, NULL, a) == TSK_ERR_NULL_POINTER);

  /* Channel 0 an impulse (scipy lfilter), channel 1 a noisy signal against direct form I here. */
  double x1 = 0, x2 = 0, y1 = 0, y2 = 0, worst = 0;
  for (int k = 0; k < 400; ++k) {
    const double xin[2] = {k == 0 ? 1.0 : 0.0, sin(0.05 * k) + 0.3 * sin(1.7 * k)};
    double y[2];
    CHECK(tsk_biquad_step(f, xin, y, 2) == TSK_OK);
    if (k < 6) CHECK(NEAR(y[0], impulse_scipy[k], 1e-15));
    const double ref = b[0] * xin[1] + b[1] * x1 + b[2] * x2 - a[1] * y1 - a[2] * y2;
    x2 = x1, x1 = xin[1], y2 = y1, y1 = ref;
    if (fabs(y[1] - ref) > worst) worst = fabs(y[1] - ref);
  }
  CHECK(worst < 1e-12);

  /* Bad steps leave the output untouched. */
  double y[2] = {-7.0, -7.0};
  const double xs[2] = {1.0, 2.0}, xnan[2] = {1.0, NAN};
  CHECK(tsk_biquad_step(NULL, xs, y, 2) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_biquad_step(f, NULL, y, 2) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_biquad_step(f, xs, NULL, 2) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_biquad_step(f, xs, y, 3) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_biquad_step(f, xnan, y, 2) == TSK_ERR_NON_FINITE);
  CHECK(all_equal(y, -7.0, 2));

  /* Reset: the impulse response starts again at b0; in place (y == x) is allowed. */
  CHECK(tsk_biquad_reset(f) == TSK_OK);
  CHECK(tsk_biquad_reset(NULL) == TSK_ERR_NULL_POINTER);
  double inplace[2] = {1.0, 2.0};
  CHECK(tsk_biquad_step(f, inplace, inplace, 2) == TSK_OK);
  CHECK(NEAR(inplace[0], b_scipy[0], 1e-15) && NEAR(inplace[1], 2.0 * b_scipy[0], 1e-15));
  tsk_biquad_free(f);
  tsk_biquad_free(NULL);

  /* First-sample initialisation: a constant passes without a transient (6 channels). */
  tsk_biquad* g = NULL;
  CHECK(tsk_biquad_new_butterworth(1e-3, 20.0, TSK_BIQUAD_INIT_FIRST_SAMPLE, 6, &g) == TSK_OK);
  const double c6[6] = {3.5, -1.0, 0.0, 2.0, 10.0, -0.25};
  double y6[6];
  int flat = 1;
  for (int k = 0; k < 50; ++k) {
    CHECK(tsk_biquad_step(g, c6, y6, 6) == TSK_OK);
    for (int i = 0; i < 6; ++i) flat &= NEAR(y6[i], c6[i], 1e-12);
  }
  CHECK(flat);
  tsk_biquad_free(g);
}

static void test_moving_average(void) {
  tsk_moving_average* m = (tsk_moving_average*)0x1;
  CHECK(tsk_moving_average_new(0, 1, &m) == TSK_ERR_FILTER_CONFIG);
  CHECK(tsk_moving_average_new(TSK_MOVING_AVERAGE_MAX_WINDOW + 1, 1, &m) == TSK_ERR_FILTER_CONFIG);
  CHECK(tsk_moving_average_new(3, 0, &m) == TSK_ERR_FILTER_CONFIG);
  CHECK(tsk_moving_average_new(3, 1, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(m == (tsk_moving_average*)0x1);
  CHECK(tsk_moving_average_new(3, 2, &m) == TSK_OK);
  const double xs[7] = {1.0, 2.0, 6.0, 10.0, -2.0, 5.0, 7.0};
  const double mean[7] = {1.0, 1.5, 3.0, 6.0, 14.0 / 3.0, 13.0 / 3.0, 10.0 / 3.0};
  for (int k = 0; k < 7; ++k) {
    const double x[2] = {xs[k], 2.0 * xs[k]};
    double y[2];
    CHECK(tsk_moving_average_step(m, x, y, 2) == TSK_OK);
    CHECK(NEAR(y[0], mean[k], 1e-12) && NEAR(y[1], 2.0 * mean[k], 1e-12));
  }
  double y[2] = {-7.0, -7.0};
  const double xnan[2] = {NAN, 0.0}, x1[2] = {4.0, 4.0};
  CHECK(tsk_moving_average_step(m, xnan, y, 2) == TSK_ERR_NON_FINITE);
  CHECK(tsk_moving_average_step(m, x1, y, 1) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_moving_average_step(NULL, x1, y, 2) == TSK_ERR_NULL_POINTER);
  CHECK(all_equal(y, -7.0, 2));
  /* The NaN did not enter the window: the next mean is over 5, 7, 4. */
  CHECK(tsk_moving_average_step(m, x1, y, 2) == TSK_OK && NEAR(y[0], 16.0 / 3.0, 1e-12));
  CHECK(tsk_moving_average_reset(m) == TSK_OK);
  CHECK(tsk_moving_average_reset(NULL) == TSK_ERR_NULL_POINTER);
  const double x8[2] = {8.0, 0.0};
  CHECK(tsk_moving_average_step(m, x1, y, 2) == TSK_OK && y[0] == 4.0);
  CHECK(tsk_moving_average_step(m, x8, y, 2) == TSK_OK && y[0] == 6.0 && y[1] == 2.0);
  tsk_moving_average_free(m);
  tsk_moving_average_free(NULL);
}

static void test_smoothing(void) {
  const double w = 20.0, dt = 1e-3;
  tsk_critically_damped_config cfg = {dt, w, INFINITY, INFINITY};
  const double zero3[3] = {0.0, 0.0, 0.0}, nan3[3] = {0.0, NAN, 0.0};
  tsk_critically_damped* cd = (tsk_critically_damped*)0x1;
  tsk_critically_damped_config bad = cfg;
  bad.natural_frequency = 0.0;
  CHECK(tsk_critically_damped_new(&bad, zero3, 3, &cd) == TSK_ERR_FILTER_CONFIG);
  bad = cfg;
  bad.max_velocity = 0.0;
  CHECK(tsk_critically_damped_new(&bad, zero3, 3, &cd) == TSK_ERR_FILTER_CONFIG);
  bad = cfg;
  bad.sample_time = NAN;
  CHECK(tsk_critically_damped_new(&bad, zero3, 3, &cd) == TSK_ERR_NON_FINITE);
  CHECK(tsk_critically_damped_new(&cfg, nan3, 3, &cd) == TSK_ERR_NON_FINITE);
  CHECK(tsk_critically_damped_new(&cfg, zero3, 9, &cd) == TSK_ERR_FILTER_CONFIG);
  CHECK(tsk_critically_damped_new(NULL, zero3, 3, &cd) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_critically_damped_new(&cfg, NULL, 3, &cd) == TSK_ERR_NULL_POINTER);
  CHECK(cd == (tsk_critically_damped*)0x1);
  CHECK(tsk_critically_damped_new(&cfg, zero3, 3, &cd) == TSK_OK);
  /* Exact step response x = r(1 − (1 + ωt)e^{−ωt}), ẋ = r ω² t e^{−ωt}. */
  const double r[3] = {0.3, -1.0, 0.0};
  double p[3], v[3], worst_p = 0, worst_v = 0;
  for (int k = 1; k <= 300; ++k) {
    CHECK(tsk_critically_damped_step(cd, r, p, v, 3) == TSK_OK);
    const double t = k * dt, e = exp(-w * t);
    for (int i = 0; i < 3; ++i) {
      worst_p = fmax(worst_p, fabs(p[i] - r[i] * (1.0 - (1.0 + w * t) * e)));
      worst_v = fmax(worst_v, fabs(v[i] - r[i] * w * w * t * e));
    }
  }
  CHECK(worst_p < 1e-12 && worst_v < 1e-10);
  double keep[3] = {-7.0, -7.0, -7.0};
  CHECK(tsk_critically_damped_step(cd, nan3, keep, NULL, 3) == TSK_ERR_NON_FINITE);
  CHECK(tsk_critically_damped_step(cd, r, keep, NULL, 2) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_critically_damped_step(cd, r, NULL, NULL, 3) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_critically_damped_step(NULL, r, keep, NULL, 3) == TSK_ERR_NULL_POINTER);
  CHECK(all_equal(keep, -7.0, 3));
  /* The rejected target did not move the state: the next step continues the closed form. */
  CHECK(tsk_critically_damped_step(cd, r, p, NULL, 3) == TSK_OK);
  CHECK(NEAR(p[0], 0.3 * (1.0 - (1.0 + w * 0.301) * exp(-w * 0.301)), 1e-12));
  CHECK(tsk_critically_damped_reset(cd, nan3, 3) == TSK_ERR_NON_FINITE);
  CHECK(tsk_critically_damped_reset(cd, zero3, 2) == TSK_ERR_SIZE_MISMATCH);
  const double start[3] = {1.0, 1.0, 1.0};
  CHECK(tsk_critically_damped_reset(cd, start, 3) == TSK_OK);
  CHECK(tsk_critically_damped_step(cd, start, p, v, 3) == TSK_OK && all_equal(p, 1.0, 3) && all_equal(v, 0.0, 3));
  tsk_critically_damped_free(cd);
  tsk_critically_damped_free(NULL);

  /* Velocity and acceleration limits hold. */
  tsk_critically_damped_config lim = {dt, w, 0.5, 2.0};
  CHECK(tsk_critically_damped_new(&lim, zero3, 3, &cd) == TSK_OK);
  const double far[3] = {1.0, -1.0, 0.2};
  double v0[3] = {0, 0, 0};
  int within = 1;
  for (int k = 0; k < 5000; ++k) {
    CHECK(tsk_critically_damped_step(cd, far, p, v, 3) == TSK_OK);
    for (int i = 0; i < 3; ++i) within &= fabs(v[i]) <= 0.5 + 1e-12 && fabs(v[i] - v0[i]) / dt <= 2.0 + 1e-9;
    memcpy(v0, v, sizeof v);
  }
  CHECK(within && NEAR(p[0], 1.0, 1e-3) && NEAR(p[1], -1.0, 1e-3));
  tsk_critically_damped_free(cd);

  /* Jerk-limited filter. */
  tsk_jerk_limited_config jc = {dt, 10.0, 0.4, 1.5, 20.0};
  tsk_jerk_limited* jl = (tsk_jerk_limited*)0x1;
  tsk_jerk_limited_config jbad = jc;
  jbad.max_jerk = INFINITY;
  CHECK(tsk_jerk_limited_new(&jbad, zero3, 2, &jl) == TSK_ERR_NON_FINITE);
  jbad = jc;
  jbad.max_acceleration = -1.0;
  CHECK(tsk_jerk_limited_new(&jbad, zero3, 2, &jl) == TSK_ERR_FILTER_CONFIG);
  CHECK(tsk_jerk_limited_new(&jc, nan3, 2, &jl) == TSK_ERR_NON_FINITE);
  CHECK(tsk_jerk_limited_new(&jc, zero3, 0, &jl) == TSK_ERR_FILTER_CONFIG);
  CHECK(jl == (tsk_jerk_limited*)0x1);
  CHECK(tsk_jerk_limited_new(&jc, zero3, 2, &jl) == TSK_OK);
  const double jr[2] = {1.0, -0.3};
  double jp[2], jv[2], ja[2], a0[2] = {0, 0}, peak_v = 0, peak_a = 0;
  within = 1;
  for (int k = 0; k < 8000; ++k) {
    CHECK(tsk_jerk_limited_step(jl, jr, jp, jv, ja, 2) == TSK_OK);
    for (int i = 0; i < 2; ++i) {
      within &= fabs(ja[i] - a0[i]) / dt <= 20.0 * (1.0 + 1e-12) && fabs(ja[i]) <= 1.5 + 1e-12 && fabs(jv[i]) <= 0.4 * 1.02;
      peak_v = fmax(peak_v, fabs(jv[i]));
      peak_a = fmax(peak_a, fabs(ja[i]));
    }
    memcpy(a0, ja, sizeof ja);
  }
  CHECK(within && peak_v > 0.36 && peak_a > 1.35); /* the limits were active */
  CHECK(NEAR(jp[0], 1.0, 1e-3) && NEAR(jp[1], -0.3, 1e-3));
  double jkeep[2] = {-7.0, -7.0};
  CHECK(tsk_jerk_limited_step(jl, nan3, jkeep, NULL, NULL, 2) == TSK_ERR_NON_FINITE);
  CHECK(tsk_jerk_limited_step(jl, jr, jkeep, NULL, NULL, 3) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_jerk_limited_step(jl, NULL, jkeep, NULL, NULL, 2) == TSK_ERR_NULL_POINTER);
  CHECK(all_equal(jkeep, -7.0, 2));
  CHECK(tsk_jerk_limited_step(jl, jr, jkeep, NULL, NULL, 2) == TSK_OK && NEAR(jkeep[0], 1.0, 1e-3));
  CHECK(tsk_jerk_limited_reset(jl, zero3, 2) == TSK_OK);
  CHECK(tsk_jerk_limited_reset(jl, nan3, 2) == TSK_ERR_NON_FINITE);
  CHECK(tsk_jerk_limited_reset(NULL, zero3, 2) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_jerk_limited_step(jl, zero3, jp, jv, ja, 2) == TSK_OK && all_equal(jp, 0.0, 2) && all_equal(ja, 0.0, 2));
  tsk_jerk_limited_free(jl);
  tsk_jerk_limited_free(NULL);
}

static void test_savgol(void) {
  double wts[5];
  CHECK(tsk_savgol_weights(5, 2, 0, 1.0, 2.0, wts, 5) == TSK_OK);
  const double classic[5] = {-3.0, 12.0, 17.0, 12.0, -3.0};
  for (int i = 0; i < 5; ++i) CHECK(NEAR(wts[i], classic[i] / 35.0, 1e-14));
  /* First derivative, centred, delta 0.5: (−2, −1, 0, 1, 2)/(10·0.5) (scipy savgol_coeffs). */
  CHECK(tsk_savgol_weights(5, 2, 1, 0.5, 2.0, wts, 5) == TSK_OK);
  for (int i = 0; i < 5; ++i) CHECK(NEAR(wts[i], (i - 2) / 5.0, 1e-13));
  double keep[5] = {-7, -7, -7, -7, -7};
  CHECK(tsk_savgol_weights(5, 2, 0, 1.0, 2.0, keep, 4) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_savgol_weights(4, 2, 0, 1.0, 2.0, keep, 4) == TSK_ERR_FILTER_CONFIG); /* even window */
  CHECK(tsk_savgol_weights(5, 5, 0, 1.0, 2.0, keep, 5) == TSK_ERR_FILTER_CONFIG);
  CHECK(tsk_savgol_weights(5, 2, 0, 0.0, 2.0, keep, 5) == TSK_ERR_FILTER_CONFIG);
  CHECK(tsk_savgol_weights(5, 2, 0, 1.0, NAN, keep, 5) == TSK_ERR_NON_FINITE);
  CHECK(tsk_savgol_weights(5, 2, 0, 1.0, 2.0, NULL, 5) == TSK_ERR_NULL_POINTER);
  CHECK(all_equal(keep, -7.0, 5));

  /* A cubic is reproduced exactly by a cubic fit, and its derivative too (edges included). */
  enum { N = 40 };
  double x[N], y[N], dy[N];
  for (int i = 0; i < N; ++i) {
    const double t = 0.1 * i;
    x[i] = 1.0 - 2.0 * t + 0.5 * t * t * t;
  }
  CHECK(tsk_savgol_filter(x, N, 9, 3, 0, 0.1, y, N) == TSK_OK);
  CHECK(tsk_savgol_filter(x, N, 9, 3, 1, 0.1, dy, N) == TSK_OK);
  double worst = 0, worst_d = 0;
  for (int i = 0; i < N; ++i) {
    const double t = 0.1 * i;
    worst = fmax(worst, fabs(y[i] - x[i]));
    worst_d = fmax(worst_d, fabs(dy[i] - (-2.0 + 1.5 * t * t)));
  }
  CHECK(worst < 1e-10 && worst_d < 1e-9);
  double out[N];
  for (int i = 0; i < N; ++i) out[i] = -7.0;
  CHECK(tsk_savgol_filter(x, 5, 7, 2, 0, 1.0, out, 5) == TSK_ERR_SIZE_MISMATCH); /* n < window */
  CHECK(tsk_savgol_filter(x, N, 9, 3, 0, 0.1, out, N - 1) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_savgol_filter(x, N, 8, 3, 0, 0.1, out, N) == TSK_ERR_FILTER_CONFIG);
  CHECK(tsk_savgol_filter(NULL, N, 9, 3, 0, 0.1, out, N) == TSK_ERR_NULL_POINTER);
  double xn[N];
  memcpy(xn, x, sizeof x);
  xn[17] = NAN;
  CHECK(tsk_savgol_filter(xn, N, 9, 3, 0, 0.1, out, N) == TSK_ERR_NON_FINITE);
  CHECK(all_equal(out, -7.0, N));
  /* In place. */
  memcpy(xn, x, sizeof x);
  CHECK(tsk_savgol_filter(xn, N, 9, 3, 0, 0.1, xn, N) == TSK_OK && memcmp(xn, y, sizeof y) == 0);
}

static void test_kalman(void) {
  tsk_ft_kalman_config c;
  CHECK(tsk_ft_kalman_config_default(NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_ft_kalman_config_default(&c) == TSK_OK);
  CHECK(c.sample_time == 0.001 && c.model == TSK_FT_MODEL_CONSTANT && c.initial_variance == 1.0 && c.gate == 0.0);
  CHECK(c.measurement_noise[0] == 1e-2 && c.measurement_noise[5] == 1e-4);
  CHECK(NEAR(c.process_noise[0], 0.1, 1e-15) && NEAR(c.process_noise[3], 1e-3, 1e-18));

  tsk_ft_filter* f = (tsk_ft_filter*)0x1;
  tsk_ft_kalman_config bad = c;
  bad.model = 5;
  CHECK(tsk_ft_filter_new_with_config(&bad, &f) == TSK_ERR_INVALID_PARAMETER);
  bad = c;
  bad.measurement_noise[2] = 0.0;
  CHECK(tsk_ft_filter_new_with_config(&bad, &f) == TSK_ERR_FILTER_CONFIG);
  bad = c;
  bad.process_noise[4] = -1.0;
  CHECK(tsk_ft_filter_new_with_config(&bad, &f) == TSK_ERR_FILTER_CONFIG);
  bad = c;
  bad.sample_time = 0.0;
  CHECK(tsk_ft_filter_new_with_config(&bad, &f) == TSK_ERR_FILTER_CONFIG);
  bad = c;
  bad.initial_variance = 0.0;
  CHECK(tsk_ft_filter_new_with_config(&bad, &f) == TSK_ERR_FILTER_CONFIG);
  bad = c;
  bad.gate = NAN;
  CHECK(tsk_ft_filter_new_with_config(&bad, &f) == TSK_ERR_NON_FINITE);
  CHECK(tsk_ft_filter_new_with_config(NULL, &f) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_ft_filter_new_with_config(&c, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(f == (tsk_ft_filter*)0x1);

  /* Constant model, gated: one step against the scalar Riccati recursion, then counters. */
  c.gate = TSK_FT_GATE_CHI2_999;
  CHECK(tsk_ft_filter_new_with_config(&c, &f) == TSK_OK);
  tsk_kalman_diagnostics d;
  CHECK(tsk_ft_filter_diagnostics(f, &d) == TSK_OK);
  CHECK(d.updated == 0 && d.state_size == 6 && isnan(d.last_mahalanobis_sq));
  const double z[6] = {2.0, -1.0, 0.5, 0.1, 0.0, -0.2};
  double est[6], cov[36];
  int32_t sample = -1;
  CHECK(tsk_ft_filter_step(f, z, est, &sample) == TSK_OK && sample == TSK_SAMPLE_FUSED);
  CHECK(tsk_ft_filter_covariance(f, cov) == TSK_OK);
  for (int i = 0; i < 6; ++i) {
    const double pm = 1.0 + c.process_noise[i] * c.sample_time, k = pm / (pm + c.measurement_noise[i]);
    CHECK(NEAR(est[i], k * z[i], 1e-14) && NEAR(cov[7 * i], (1.0 - k) * pm, 1e-14));
  }
  CHECK(cov[1] == 0.0 && cov[6] == 0.0);
  double rate[6] = {-7, -7, -7, -7, -7, -7};
  CHECK(tsk_ft_filter_rate(f, rate) == TSK_ERR_INVALID_PARAMETER && all_equal(rate, -7.0, 6));
  for (int k = 0; k < 300; ++k) CHECK(tsk_ft_filter_step(f, z, est, NULL) == TSK_OK);
  const double znan[6] = {NAN, 0, 0, 0, 0, 0}, zspike[6] = {2.0, -1.0, 60.0, 0.1, 0.0, -0.2};
  CHECK(tsk_ft_filter_step(f, znan, est, &sample) == TSK_OK && sample == TSK_SAMPLE_REJECTED_NON_FINITE);
  CHECK(tsk_ft_filter_step(f, zspike, est, &sample) == TSK_OK && sample == TSK_SAMPLE_REJECTED_OUTLIER);
  CHECK(NEAR(est[2], 0.5, 1e-3)); /* the spike was not fused */
  CHECK(tsk_ft_filter_diagnostics(f, &d) == TSK_OK);
  CHECK(d.updated == 301 && d.rejected_non_finite == 1 && d.rejected_outlier == 1 && d.last_mahalanobis_sq > TSK_FT_GATE_CHI2_999);
  CHECK(tsk_ft_filter_diagnostics(NULL, &d) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_ft_filter_diagnostics(f, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_ft_filter_covariance(f, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_ft_filter_rate(NULL, rate) == TSK_ERR_NULL_POINTER);
  tsk_ft_filter_free(f);

  /* Constant-rate model tracks a 5 N/s ramp without lag and estimates its rate. */
  tsk_ft_kalman_config cr;
  tsk_ft_kalman_config_default(&cr);
  cr.model = TSK_FT_MODEL_CONSTANT_RATE;
  for (int i = 0; i < 6; ++i) cr.process_noise[i] = 10.0, cr.measurement_noise[i] = 0.01;
  CHECK(tsk_ft_filter_new_with_config(&cr, &f) == TSK_OK);
  for (int k = 1; k <= 3000; ++k) {
    double zr[6];
    for (int i = 0; i < 6; ++i) zr[i] = 5.0 * k * 1e-3 * (i + 1) / 6.0;
    CHECK(tsk_ft_filter_step(f, zr, est, NULL) == TSK_OK);
  }
  CHECK(tsk_ft_filter_rate(f, rate) == TSK_OK);
  CHECK(NEAR(est[5], 15.0, 1e-6) && NEAR(rate[5], 5.0, 1e-4) && NEAR(rate[0], 5.0 / 6.0, 1e-4));
  CHECK(tsk_ft_filter_diagnostics(f, &d) == TSK_OK && d.state_size == 12 && d.updated == 3000);
  tsk_ft_filter_free(f);
}

static void test_wrench_pipeline(void) {
  tsk_wrench_config c;
  CHECK(tsk_wrench_config_default(NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_wrench_config_default(&c) == TSK_OK);
  CHECK(c.flange_t_sensor[0] == 1.0 && c.flange_t_sensor[5] == 1.0 && c.flange_t_sensor[15] == 1.0 && c.flange_t_sensor[12] == 0.0);
  CHECK(c.gravity_in_base[2] == -9.81 && c.tool_mass == 0.0 && c.kalman.model == TSK_FT_MODEL_CONSTANT);

  tsk_wrench_pipeline* p = (tsk_wrench_pipeline*)0x1;
  tsk_wrench_config bad = c;
  bad.flange_t_ee[3] = 0.1034; /* translation written row-major: last row is not 0 0 0 1 */
  CHECK(tsk_wrench_pipeline_new(&bad, &p) == TSK_ERR_NOT_A_TRANSFORM);
  char msg[256];
  CHECK(tsk_last_error_message(msg, sizeof msg, NULL) == TSK_OK && strstr(msg, "flange_t_ee") != NULL);
  bad = c;
  bad.flange_t_sensor[0] = 1.001; /* not orthonormal */
  CHECK(tsk_wrench_pipeline_new(&bad, &p) == TSK_ERR_NOT_A_TRANSFORM);
  bad = c;
  bad.flange_t_sensor[0] = bad.flange_t_sensor[5] = -1.0;
  bad.flange_t_sensor[10] = -1.0; /* det −1 */
  CHECK(tsk_wrench_pipeline_new(&bad, &p) == TSK_ERR_NOT_A_TRANSFORM);
  bad = c;
  bad.flange_t_sensor[13] = NAN;
  CHECK(tsk_wrench_pipeline_new(&bad, &p) == TSK_ERR_NON_FINITE);
  bad = c;
  bad.tool_mass = -0.1;
  CHECK(tsk_wrench_pipeline_new(&bad, &p) == TSK_ERR_FILTER_CONFIG);
  bad = c;
  bad.tool_com_in_flange[1] = NAN;
  CHECK(tsk_wrench_pipeline_new(&bad, &p) == TSK_ERR_NON_FINITE);
  bad = c;
  bad.kalman.model = -1;
  CHECK(tsk_wrench_pipeline_new(&bad, &p) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_wrench_pipeline_new(NULL, &p) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_wrench_pipeline_new(&c, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(p == (tsk_wrench_pipeline*)0x1);

  /* A 0.7 kg tool, EE 0.1 m beyond the flange, sensor at the flange. */
  const double mass = 0.7, com[3] = {0.01, -0.005, 0.06}, bias[6] = {3.1, -2.4, 5.7, 0.12, -0.08, 0.05};
  c.tool_mass = mass;
  memcpy(c.tool_com_in_flange, com, sizeof com);
  c.flange_t_ee[14] = 0.1;
  c.kalman.measurement_noise[3] = c.kalman.measurement_noise[4] = c.kalman.measurement_noise[5] = 1e-2;
  CHECK(tsk_wrench_pipeline_new(&c, &p) == TSK_OK);
  const double none[3] = {0, 0, 0}, origin[3] = {0, 0, 0};
  double ra[9], rb[9];
  rotation_zyx(0.6, -0.4, 1.1, ra);
  rotation_zyx(PI, 0.0, 0.3, rb); /* tool pointing down */
  tsk_wrench_input in;
  synthetic_reading(ra, mass, com, bias, none, in.raw_in_sensor);
  pose_from(ra, origin, in.o_t_ee);

  tsk_wrench_input bad_in = in;
  bad_in.raw_in_sensor[2] = NAN;
  CHECK(tsk_wrench_pipeline_tare(p, &bad_in) == TSK_ERR_NON_FINITE);
  bad_in = in;
  bad_in.o_t_ee[1] *= 2.0;
  CHECK(tsk_wrench_pipeline_tare(p, &bad_in) == TSK_ERR_NOT_A_TRANSFORM);
  CHECK(tsk_wrench_pipeline_tare(NULL, &in) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_wrench_pipeline_tare(p, NULL) == TSK_ERR_NULL_POINTER);
  double got[6];
  CHECK(tsk_wrench_pipeline_bias(p, got) == TSK_OK && all_equal(got, 0.0, 6)); /* failed tares changed nothing */
  CHECK(tsk_wrench_pipeline_tare(p, &in) == TSK_OK);
  CHECK(tsk_wrench_pipeline_bias(p, got) == TSK_OK);
  for (int i = 0; i < 6; ++i) CHECK(NEAR(got[i], bias[i], 1e-12));
  CHECK(tsk_wrench_pipeline_bias(p, NULL) == TSK_ERR_NULL_POINTER);

  /* Pressing with 10 N along base −z at the sensor origin, tool pointing down. */
  const double contact_base[3] = {0.0, 0.0, -10.0};
  double contact_s[3], contact_ee[3], lever_ee[3] = {0.0, 0.0, -0.1}, torque_ee[3];
  mat_t_vec(rb, contact_base, contact_s);
  memcpy(contact_ee, contact_s, sizeof contact_s); /* EE axes = flange axes = sensor axes */
  cross(lever_ee, contact_ee, torque_ee);
  synthetic_reading(rb, mass, com, bias, contact_s, in.raw_in_sensor);
  pose_from(rb, origin, in.o_t_ee);
  tsk_wrench_output out;
  for (int k = 0; k < 1500; ++k) CHECK(tsk_wrench_pipeline_step(p, &in, &out) == TSK_OK && out.sample_status == TSK_SAMPLE_FUSED);
  for (int i = 0; i < 3; ++i) {
    CHECK(NEAR(out.in_sensor[i], contact_s[i], 1e-6) && NEAR(out.in_sensor[3 + i], 0.0, 1e-6));
    CHECK(NEAR(out.in_ee[i], contact_ee[i], 1e-6) && NEAR(out.in_ee[3 + i], torque_ee[i], 1e-6));
    CHECK(NEAR(out.in_base[i], contact_base[i], 1e-6));
  }
  double torque_base[3];
  mat_vec(rb, torque_ee, torque_base);
  for (int i = 0; i < 3; ++i) CHECK(NEAR(out.in_base[3 + i], torque_base[i], 1e-6));
  /* Covariances: symmetric, and the force-block trace is rotation invariant. */
  int sym = 1;
  for (int r = 0; r < 6; ++r)
    for (int q = 0; q < 6; ++q) sym &= NEAR(out.cov_base[6 * q + r], out.cov_base[6 * r + q], 1e-15);
  CHECK(sym);
  const double tr_s = out.cov_sensor[0] + out.cov_sensor[7] + out.cov_sensor[14];
  const double tr_b = out.cov_base[0] + out.cov_base[7] + out.cov_base[14];
  CHECK(tr_s > 0.0 && NEAR(tr_b, tr_s, 1e-12 * tr_s));

  /* A NaN reading is not fused (OK, sample_status 1); a NaN pose keeps the base output. */
  tsk_wrench_input nan_in = in;
  nan_in.raw_in_sensor[4] = NAN;
  CHECK(tsk_wrench_pipeline_step(p, &nan_in, &out) == TSK_OK && out.sample_status == TSK_SAMPLE_REJECTED_NON_FINITE);
  CHECK(NEAR(out.in_base[2], -10.0, 1e-6));
  nan_in = in;
  nan_in.o_t_ee[5] = NAN;
  const double base_before = out.in_base[2];
  CHECK(tsk_wrench_pipeline_step(p, &nan_in, &out) == TSK_OK && out.sample_status == TSK_SAMPLE_REJECTED_NON_FINITE);
  CHECK(out.in_base[2] == base_before);
  /* A finite pose that is not a transform (here the row-major transpose of a translated pose). */
  tsk_wrench_input rowmajor = in;
  double colmajor[16];
  pose_from(rb, (const double[3]){0.3, 0.0, 0.5}, colmajor);
  for (int r = 0; r < 4; ++r)
    for (int q = 0; q < 4; ++q) rowmajor.o_t_ee[4 * r + q] = colmajor[4 * q + r];
  tsk_wrench_output kept;
  memset(&kept, 0x5a, sizeof kept);
  tsk_wrench_output probe = kept;
  CHECK(tsk_wrench_pipeline_step(p, &rowmajor, &probe) == TSK_ERR_NOT_A_TRANSFORM);
  CHECK(memcmp(&probe, &kept, sizeof kept) == 0);
  CHECK(tsk_wrench_pipeline_step(NULL, &in, &out) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_wrench_pipeline_step(p, NULL, &out) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_wrench_pipeline_step(p, &in, NULL) == TSK_ERR_NULL_POINTER);
  tsk_kalman_diagnostics d;
  CHECK(tsk_wrench_pipeline_diagnostics(p, &d) == TSK_OK);
  CHECK(d.updated == 1500 && d.rejected_non_finite == 2 && d.rejected_outlier == 0 && d.state_size == 6);
  CHECK(tsk_wrench_pipeline_diagnostics(NULL, &d) == TSK_ERR_NULL_POINTER);

  /* set_bias: NaN keeps the old bias. */
  const double nb[6] = {0, 0, NAN, 0, 0, 0}, zb[6] = {1, 2, 3, 4, 5, 6};
  CHECK(tsk_wrench_pipeline_set_bias(p, nb) == TSK_ERR_NON_FINITE);
  CHECK(tsk_wrench_pipeline_set_bias(p, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_wrench_pipeline_bias(p, got) == TSK_OK && NEAR(got[0], bias[0], 1e-12));
  CHECK(tsk_wrench_pipeline_set_bias(p, zb) == TSK_OK);
  CHECK(tsk_wrench_pipeline_bias(p, got) == TSK_OK && memcmp(got, zb, sizeof zb) == 0);
  tsk_wrench_pipeline_free(p);
  tsk_wrench_pipeline_free(NULL);

  /* Constant-rate pipeline: a 5 N/s press along base −z is tracked in the base frame. */
  tsk_wrench_config cr;
  tsk_wrench_config_default(&cr);
  cr.kalman.model = TSK_FT_MODEL_CONSTANT_RATE;
  for (int i = 0; i < 6; ++i) cr.kalman.process_noise[i] = 50.0, cr.kalman.measurement_noise[i] = 0.01;
  CHECK(tsk_wrench_pipeline_new(&cr, &p) == TSK_OK);
  for (int k = 1; k <= 2000; ++k) {
    const double push[3] = {0.0, 0.0, -5.0 * k * 1e-3};
    double push_s[3];
    mat_t_vec(rb, push, push_s);
    synthetic_reading(rb, 0.0, none, (const double[6]){0}, push_s, in.raw_in_sensor);
    CHECK(tsk_wrench_pipeline_step(p, &in, &out) == TSK_OK);
  }
  CHECK(NEAR(out.in_base[2], -10.0, 1e-3) && NEAR(out.in_base[0], 0.0, 1e-3));
  CHECK(tsk_wrench_pipeline_diagnostics(p, &d) == TSK_OK && d.state_size == 12);
  tsk_wrench_pipeline_free(p);
}

static void test_franka_front_end(void) {
  tsk_ft_kalman_config c;
  tsk_ft_kalman_config_default(&c);
  tsk_franka_wrench_filter* f = (tsk_franka_wrench_filter*)0x1;
  tsk_ft_kalman_config bad = c;
  bad.measurement_noise[0] = -1.0;
  CHECK(tsk_franka_wrench_filter_new(&bad, &f) == TSK_ERR_FILTER_CONFIG);
  CHECK(tsk_franka_wrench_filter_new(NULL, &f) == TSK_ERR_NULL_POINTER);
  CHECK(f == (tsk_franka_wrench_filter*)0x1);
  CHECK(tsk_franka_wrench_filter_new(&c, &f) == TSK_OK);
  const double offset[6] = {1.2, -0.7, 2.5, 0.1, 0.0, -0.2}, nan6[6] = {0, NAN, 0, 0, 0, 0};
  CHECK(tsk_franka_wrench_filter_tare(f, nan6) == TSK_ERR_NON_FINITE);
  CHECK(tsk_franka_wrench_filter_tare(NULL, offset) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_franka_wrench_filter_tare(f, offset) == TSK_OK);
  double r[9], pose[16];
  rotation_zyx(PI, 0.0, 0.0, r); /* flipped EE: base −z is EE +z */
  pose_from(r, (const double[3]){0.4, 0.0, 0.3}, pose);
  double w[6];
  for (int i = 0; i < 6; ++i) w[i] = offset[i];
  w[2] += -10.0;
  tsk_wrench_output out;
  for (int k = 0; k < 2000; ++k) CHECK(tsk_franka_wrench_filter_step(f, w, pose, &out) == TSK_OK);
  CHECK(NEAR(out.in_base[2], -10.0, 1e-3) && NEAR(out.in_base[0], 0.0, 1e-3) && NEAR(out.in_base[3], 0.0, 1e-3));
  CHECK(NEAR(out.in_ee[2], 10.0, 1e-3) && memcmp(out.in_sensor, out.in_ee, sizeof out.in_ee) == 0);
  double bad_pose[16];
  memcpy(bad_pose, pose, sizeof pose);
  bad_pose[11] = 1.0;
  tsk_wrench_output kept, probe;
  memset(&kept, 0x5a, sizeof kept);
  probe = kept;
  CHECK(tsk_franka_wrench_filter_step(f, w, bad_pose, &probe) == TSK_ERR_NOT_A_TRANSFORM);
  CHECK(tsk_franka_wrench_filter_step(f, NULL, pose, &probe) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_franka_wrench_filter_step(f, w, NULL, &probe) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_franka_wrench_filter_step(f, w, pose, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(memcmp(&probe, &kept, sizeof kept) == 0);
  CHECK(tsk_franka_wrench_filter_step(f, nan6, pose, &out) == TSK_OK && out.sample_status == TSK_SAMPLE_REJECTED_NON_FINITE);
  tsk_kalman_diagnostics d;
  CHECK(tsk_franka_wrench_filter_diagnostics(f, &d) == TSK_OK && d.updated == 2000 && d.rejected_non_finite == 1);
  CHECK(tsk_franka_wrench_filter_diagnostics(f, NULL) == TSK_ERR_NULL_POINTER);
  tsk_franka_wrench_filter_free(f);
  tsk_franka_wrench_filter_free(NULL);
}

static void test_identify_tool(void) {
  /* Sensor turned 0.3 rad about z and 2 cm beyond the flange; EE turned −π/4, 0.1034 m out. */
  tsk_wrench_config m;
  tsk_wrench_config_default(&m);
  double rs[9], re[9];
  rotation_zyx(0.0, 0.0, 0.3, rs);
  rotation_zyx(0.0, 0.0, -PI / 4, re);
  pose_from(rs, (const double[3]){0.0, 0.0, 0.02}, m.flange_t_sensor);
  pose_from(re, (const double[3]){0.0, 0.0, 0.1034}, m.flange_t_ee);
  const double mass = 0.7, com_s[3] = {0.012, -0.004, 0.055}, bias[6] = {-1.5, 0.8, 4.2, 0.03, -0.06, 0.02};
  enum { K = 12 };
  double raw[6 * K], poses[16 * K];
  for (int k = 0; k < K; ++k) {
    double ree[9], tmp[9], ros[9];
    rotation_zyx(0.5 * k, 0.9 * sin(1.3 * k), 0.7 * k, ree);
    /* O_R_S = O_R_EE · F_R_EEᵀ · F_R_S */
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        tmp[3 * i + j] = 0;
        for (int l = 0; l < 3; ++l) tmp[3 * i + j] += ree[3 * i + l] * re[3 * j + l];
      }
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        ros[3 * i + j] = 0;
        for (int l = 0; l < 3; ++l) ros[3 * i + j] += tmp[3 * i + l] * rs[3 * l + j];
      }
    synthetic_reading(ros, mass, com_s, bias, (const double[3]){0, 0, 0}, raw + 6 * k);
    pose_from(ree, (const double[3]){0.3, 0.1 * k, 0.5}, poses + 16 * k);
  }
  tsk_identified_tool id, kept;
  memset(&kept, 0x5a, sizeof kept);
  id = kept;
  CHECK(tsk_identify_tool(&m, raw, poses, 2, &id) == TSK_ERR_DEGENERATE);
  double same[16 * 4], raw4[6 * 4];
  for (int k = 0; k < 4; ++k) memcpy(same + 16 * k, poses, 16 * sizeof(double)), memcpy(raw4 + 6 * k, raw, 6 * sizeof(double));
  CHECK(tsk_identify_tool(&m, raw4, same, 4, &id) == TSK_ERR_DEGENERATE); /* one orientation */
  double raw_nan[6 * K];
  memcpy(raw_nan, raw, sizeof raw);
  raw_nan[13] = NAN;
  CHECK(tsk_identify_tool(&m, raw_nan, poses, K, &id) == TSK_ERR_NON_FINITE);
  double poses_bad[16 * K];
  memcpy(poses_bad, poses, sizeof poses);
  poses_bad[16 * 5 + 7] = 0.2;
  CHECK(tsk_identify_tool(&m, raw, poses_bad, K, &id) == TSK_ERR_NOT_A_TRANSFORM);
  CHECK(tsk_identify_tool(&m, NULL, poses, K, &id) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_identify_tool(&m, raw, poses, K, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_identify_tool(&m, raw, poses, SIZE_MAX / 4, &id) == TSK_ERR_SIZE_MISMATCH);
  CHECK(memcmp(&id, &kept, sizeof id) == 0);

  CHECK(tsk_identify_tool(&m, raw, poses, K, &id) == TSK_OK);
  CHECK(NEAR(id.mass, mass, 1e-9));
  for (int i = 0; i < 3; ++i) CHECK(NEAR(id.com_in_sensor[i], com_s[i], 1e-9));
  for (int i = 0; i < 6; ++i) CHECK(NEAR(id.bias[i], bias[i], 1e-9));
  CHECK(id.rms_force_residual < 1e-9 && id.rms_torque_residual < 1e-9);
  double com_f[3];
  mat_vec(rs, com_s, com_f);
  com_f[2] += 0.02;
  for (int i = 0; i < 3; ++i) CHECK(NEAR(id.com_in_flange[i], com_f[i], 1e-9));

  /* The identified tool drives a pipeline: contact-free readings at new poses read ≈ 0. */
  m.tool_mass = id.mass;
  memcpy(m.tool_com_in_flange, id.com_in_flange, sizeof com_f);
  tsk_wrench_pipeline* p = NULL;
  CHECK(tsk_wrench_pipeline_new(&m, &p) == TSK_OK);
  CHECK(tsk_wrench_pipeline_set_bias(p, id.bias) == TSK_OK);
  tsk_wrench_input in;
  memcpy(in.raw_in_sensor, raw + 6 * 7, sizeof in.raw_in_sensor);
  memcpy(in.o_t_ee, poses + 16 * 7, sizeof in.o_t_ee);
  tsk_wrench_output out;
  for (int k = 0; k < 200; ++k) CHECK(tsk_wrench_pipeline_step(p, &in, &out) == TSK_OK);
  for (int i = 0; i < 6; ++i) CHECK(NEAR(out.in_base[i], 0.0, 1e-8));
  tsk_wrench_pipeline_free(p);

  /* NULL mounting: sensor = EE = flange. */
  for (int k = 0; k < K; ++k) {
    double ree[9];
    rotation_zyx(0.5 * k, 0.9 * sin(1.3 * k), 0.7 * k, ree);
    synthetic_reading(ree, mass, com_s, bias, (const double[3]){0, 0, 0}, raw + 6 * k);
  }
  CHECK(tsk_identify_tool(NULL, raw, poses, K, &id) == TSK_OK && NEAR(id.mass, mass, 1e-9) && NEAR(id.com_in_flange[2], com_s[2], 1e-9));
}

static void test_metrics(void) {
  const double ratings[6] = {12.0, 6.0, 9.0, 3.0, 15.0, 0.0}, weights[6] = {5.0, 1.0, 3.0, 2.0, 4.0, 0.0};
  double v = -7.0;
  CHECK(tsk_tlx_raw(ratings, TSK_THESIS_TLX_SCALE_MAX, &v) == TSK_OK && NEAR(v, 7.5, 1e-15));
  CHECK(tsk_tlx_weighted(ratings, weights, TSK_THESIS_TLX_SCALE_MAX, &v) == TSK_OK && NEAR(v, 159.0 / 15.0, 1e-12));
  v = -7.0;
  const double w16[6] = {5, 5, 5, 0, 0, 1}, w6[6] = {6, 5, 4, 0, 0, 0}, wfrac[6] = {4.5, 4.5, 3, 3, 0, 0}, r22[6] = {22, 0, 0, 0, 0, 0};
  const double rnan[6] = {NAN, 0, 0, 0, 0, 0};
  CHECK(tsk_tlx_weighted(ratings, w16, 21.0, &v) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_tlx_weighted(ratings, w6, 21.0, &v) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_tlx_weighted(ratings, wfrac, 21.0, &v) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_tlx_weighted(ratings, rnan, 21.0, &v) == TSK_ERR_NON_FINITE);
  CHECK(tsk_tlx_raw(r22, 21.0, &v) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_tlx_raw(rnan, 21.0, &v) == TSK_ERR_NON_FINITE);
  CHECK(tsk_tlx_raw(ratings, 0.0, &v) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_tlx_raw(NULL, 21.0, &v) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_tlx_raw(ratings, 21.0, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_tlx_weighted(ratings, NULL, 21.0, &v) == TSK_ERR_NULL_POINTER);
  CHECK(v == -7.0);

  const double force[3] = {9.0, 10.0, 11.0}, desired = 10.0, dnan = NAN, fnan[2] = {1.0, NAN};
  tsk_force_statistics fs, fkept;
  memset(&fkept, 0x5a, sizeof fkept);
  CHECK(tsk_force_statistics_of(force, 3, &desired, &fs) == TSK_OK);
  CHECK(NEAR(fs.mean, 10.0, 1e-15) && NEAR(fs.variance, 1.0, 1e-15) && NEAR(fs.mean_abs_error, 2.0 / 3.0, 1e-15) && fs.samples == 3);
  CHECK(tsk_force_statistics_of(force, 1, NULL, &fs) == TSK_OK && fs.variance == 0.0 && isnan(fs.mean_abs_error));
  fs = fkept;
  CHECK(tsk_force_statistics_of(force, 0, NULL, &fs) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_force_statistics_of(fnan, 2, NULL, &fs) == TSK_ERR_NON_FINITE);
  CHECK(tsk_force_statistics_of(force, 3, &dnan, &fs) == TSK_ERR_NON_FINITE);
  CHECK(tsk_force_statistics_of(NULL, 3, NULL, &fs) == TSK_ERR_NULL_POINTER);
  CHECK(memcmp(&fs, &fkept, sizeof fs) == 0);

  /* Rectangle 4×2 at (1, 1), both windings; then rotated by 30° about its centre. */
  const double rect[8] = {1, 1, 5, 1, 5, 3, 1, 3}, rect_rev[8] = {1, 3, 5, 3, 5, 1, 1, 1};
  tsk_region_properties rp, rp2, rkept;
  CHECK(tsk_contour_properties(rect, 4, &rp) == TSK_OK && tsk_contour_properties(rect_rev, 4, &rp2) == TSK_OK);
  CHECK(NEAR(rp.area, 8.0, 1e-12) && NEAR(rp.centroid[0], 3.0, 1e-12) && NEAR(rp.centroid[1], 2.0, 1e-12));
  CHECK(NEAR(rp.moments.mu20, 8.0 * 16.0 / 12.0, 1e-12) && NEAR(rp.moments.mu02, 8.0 * 4.0 / 12.0, 1e-12) && NEAR(rp.moments.mu11, 0.0, 1e-12));
  CHECK(NEAR(rp.moments.m00, rp2.moments.m00, 1e-15) && NEAR(rp.moments.m11, rp2.moments.m11, 1e-12));
  CHECK(NEAR(rp.orientation, 0.0, 1e-12));
  CHECK(NEAR(rp.major_axis, 4.0 * sqrt(16.0 / 12.0), 1e-12) && NEAR(rp.minor_axis, 4.0 * sqrt(4.0 / 12.0), 1e-12));
  double rot[8];
  const double ang = PI / 6;
  for (int i = 0; i < 4; ++i) {
    const double dx = rect[2 * i] - 3.0, dy = rect[2 * i + 1] - 2.0;
    rot[2 * i] = 3.0 + cos(ang) * dx - sin(ang) * dy;
    rot[2 * i + 1] = 2.0 + sin(ang) * dx + cos(ang) * dy;
  }
  CHECK(tsk_contour_properties(rot, 4, &rp) == TSK_OK && NEAR(rp.orientation, ang, 1e-12) && NEAR(rp.area, 8.0, 1e-12));
  memset(&rkept, 0x5a, sizeof rkept);
  rp = rkept;
  const double line[6] = {0, 0, 1, 1, 2, 2};
  double rect_nan[8];
  memcpy(rect_nan, rect, sizeof rect);
  rect_nan[3] = NAN;
  CHECK(tsk_contour_properties(line, 3, &rp) == TSK_ERR_DEGENERATE);
  CHECK(tsk_contour_properties(rect, 2, &rp) == TSK_ERR_DEGENERATE);
  CHECK(tsk_contour_properties(rect_nan, 4, &rp) == TSK_ERR_NON_FINITE);
  CHECK(tsk_contour_properties(NULL, 4, &rp) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_contour_properties(rect, SIZE_MAX, &rp) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_contour_properties(rect, 4, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(memcmp(&rp, &rkept, sizeof rp) == 0);

  /* The same rectangle as a mask of pixel centres (4×2 pixels in an 8×6 image). */
  unsigned char mask[48] = {0};
  for (int y = 1; y < 3; ++y)
    for (int x = 1; x < 5; ++x) mask[8 * y + x] = 255;
  CHECK(tsk_mask_properties(mask, 8, 6, &rp) == TSK_OK && rp.area == 8.0 && rp.centroid[0] == 2.5 && rp.centroid[1] == 1.5);
  CHECK(NEAR(rp.moments.mu20, 2.0 * (2.25 + 0.25 + 0.25 + 2.25), 1e-12) && NEAR(rp.moments.mu02, 8.0 * 0.25, 1e-12));
  const unsigned char empty[48] = {0};
  rp = rkept;
  CHECK(tsk_mask_properties(empty, 8, 6, &rp) == TSK_ERR_DEGENERATE);
  CHECK(tsk_mask_properties(NULL, 8, 6, &rp) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_mask_properties(mask, SIZE_MAX, 2, &rp) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_mask_properties(NULL, 0, 0, &rp) == TSK_ERR_DEGENERATE);
  CHECK(memcmp(&rp, &rkept, sizeof rp) == 0);

  /* Table mapping of the thesis setup: each marker lands on its corner of the 12.5 cm square. */
  const double markers[8] = {102.0, 95.0, 88.0, 610.0, 640.0, 580.0, 600.0, 120.0};
  const double corners[8] = {0.0, 0.0, 0.0, 0.125, 0.125, 0.125, 0.125, 0.0};
  tsk_table_mapping tm, tkept;
  memset(&tkept, 0x5a, sizeof tkept);
  tm = tkept;
  const double collinear[8] = {0, 0, 1, 1, 2, 2, 0, 1};
  CHECK(tsk_table_mapping_new(collinear, 500.0, 0.125, &tm) == TSK_ERR_DEGENERATE);
  CHECK(tsk_table_mapping_new(markers, 0.0, 0.125, &tm) == TSK_ERR_FILTER_CONFIG);
  CHECK(tsk_table_mapping_new(markers, 500.0, NAN, &tm) == TSK_ERR_NON_FINITE);
  CHECK(tsk_table_mapping_new(NULL, 500.0, 0.125, &tm) == TSK_ERR_NULL_POINTER);
  CHECK(memcmp(&tm, &tkept, sizeof tm) == 0);
  CHECK(tsk_table_mapping_new(markers, TSK_THESIS_RECTIFIED_PX, TSK_THESIS_TABLE_SQUARE_M, &tm) == TSK_OK);
  CHECK(tm.metres_per_px == 0.125 / 500.0 && tm.image_to_rectified[8] == 1.0);
  double table[8];
  CHECK(tsk_table_mapping_apply(&tm, markers, 4, table) == TSK_OK);
  for (int i = 0; i < 8; ++i) CHECK(NEAR(table[i], corners[i], 1e-12));
  double inplace[8];
  memcpy(inplace, markers, sizeof markers);
  CHECK(tsk_table_mapping_apply(&tm, inplace, 4, inplace) == TSK_OK && memcmp(inplace, table, sizeof table) == 0);
  /* A pixel on the line sent to infinity (h31·x + h32·y + h33 = 0 at x = 0). */
  const double horizon[4] = {300.0, 200.0, 0.0, -tm.image_to_rectified[8] / tm.image_to_rectified[7]};
  const double pnan[4] = {300.0, NAN, 1.0, 1.0};
  double tout[4] = {-7, -7, -7, -7};
  CHECK(tsk_table_mapping_apply(&tm, horizon, 2, tout) == TSK_ERR_DEGENERATE);
  CHECK(tsk_table_mapping_apply(&tm, pnan, 2, tout) == TSK_ERR_NON_FINITE);
  tsk_table_mapping tbad = tm;
  tbad.metres_per_px = 0.0;
  CHECK(tsk_table_mapping_apply(&tbad, markers, 2, tout) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_table_mapping_apply(NULL, markers, 2, tout) == TSK_ERR_NULL_POINTER);
  CHECK(tsk_table_mapping_apply(&tm, markers, 2, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(all_equal(tout, -7.0, 4));
  CHECK(tsk_table_mapping_apply(&tm, NULL, 0, NULL) == TSK_OK);

  const double heights[5] = {3.0, 3.2, 2.8, 3.4, 2.6};
  tsk_thickness_statistics ts, tskept;
  CHECK(tsk_thickness_statistics_of(heights, 5, &ts) == TSK_OK);
  CHECK(NEAR(ts.mean, 3.0, 1e-12) && NEAR(ts.variance, 0.1, 1e-12) && NEAR(ts.std_dev, sqrt(0.1), 1e-12) && ts.min == 2.6 && ts.max == 3.4);
  memset(&tskept, 0x5a, sizeof tskept);
  ts = tskept;
  const double hnan[3] = {1.0, NAN, 2.0};
  CHECK(tsk_thickness_statistics_of(heights, 1, &ts) == TSK_ERR_SIZE_MISMATCH);
  CHECK(tsk_thickness_statistics_of(hnan, 3, &ts) == TSK_ERR_NON_FINITE);
  CHECK(tsk_thickness_statistics_of(NULL, 3, &ts) == TSK_ERR_NULL_POINTER);
  CHECK(memcmp(&ts, &tskept, sizeof ts) == 0);

  double dev = -7.0;
  CHECK(tsk_ultrasound_centre_deviation(640.0, 160.0, &dev) == TSK_OK && NEAR(dev, 0.5, 1e-15));
  CHECK(tsk_ultrasound_centre_deviation(640.0, 320.0, &dev) == TSK_OK && dev == 0.0);
  dev = -7.0;
  CHECK(tsk_ultrasound_centre_deviation(0.0, 1.0, &dev) == TSK_ERR_INVALID_PARAMETER);
  CHECK(tsk_ultrasound_centre_deviation(640.0, NAN, &dev) == TSK_ERR_NON_FINITE);
  CHECK(tsk_ultrasound_centre_deviation(640.0, 1.0, NULL) == TSK_ERR_NULL_POINTER);
  CHECK(dev == -7.0);
}

int main(void) {
  CHECK(strstr(tsk_status_str(TSK_ERR_NOT_A_TRANSFORM), "transform") != NULL);
  CHECK(TSK_ERR_NOT_A_TRANSFORM == 602);
  test_biquad();
  test_moving_average();
  test_smoothing();
  test_savgol();
  test_kalman();
  test_wrench_pipeline();
  test_franka_front_end();
  test_identify_tool();
  test_metrics();
  return tsk_check_summary();
}
