/* Test client: polls spacenavd through the driver at 1 kHz for the given seconds and prints
 * one JSON line per event batch: time, raw (normalised), bias, twist, mode, presses, bounces. */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "teleskill_spacemouse.h"

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return ts.tv_sec + ts.tv_nsec * 1e-9;
}

int main(int argc, char** argv) {
  double seconds = argc > 1 ? atof(argv[1]) : 5.0;
  tsk_sm_config cfg;
  tsk_sm_config_default(&cfg);
  tsk_sm_filter f;
  if (tsk_sm_filter_init(&f, &cfg) != 0) return 2;
  if (tsk_sm_device_open() != 0) { fprintf(stderr, "spnav_open failed\n"); return 3; }
  printf("{\"ready\": true}\n");
  fflush(stdout);
  double t0 = now_s(), last = t0;
  struct timespec ms = {0, 1000000L};
  while (now_s() - t0 < seconds) {
    double t = now_s();
    int n = tsk_sm_device_poll(&f, t - t0);
    double tw[6];
    tsk_sm_filter_twist(&f, t - last, tw);
    last = t;
    if (n > 0 || ((long)((t - t0) * 1000) % 100) == 0) {
      printf("{\"t\": %.4f, \"events\": %d, \"raw\": [%.10g,%.10g,%.10g,%.10g,%.10g,%.10g], \"bias\": [%.10g,%.10g,%.10g,%.10g,%.10g,%.10g], \"twist\": [%.10g,%.10g,%.10g,%.10g,%.10g,%.10g], \"mode\": %d, \"presses\": %lu, \"bounces\": %lu}\n",
             t - t0, n, f.raw[0], f.raw[1], f.raw[2], f.raw[3], f.raw[4], f.raw[5], f.bias[0], f.bias[1], f.bias[2], f.bias[3], f.bias[4], f.bias[5],
             tw[0], tw[1], tw[2], tw[3], tw[4], tw[5], (int)f.mode, f.presses, f.bounces);
      fflush(stdout);
    }
    nanosleep(&ms, NULL);
  }
  tsk_sm_device_close();
  return 0;
}
