#!/usr/bin/env bash
# LCM encode and publish: teleskill vs lcm-gen's C encoder and liblcm's C publisher, side by side, inside a
# network namespace this script creates (loopback + 224.0.0.0/4 on lo; the host's routes stay untouched).
# usage: sudo bench/lcm_vs_lcmgen.sh [STREAM_SECONDS]   (needs root, iproute2, pip lcm, cc; builds release)
set -euo pipefail
cd "$(dirname "$0")/.."
STREAM="${1:-0}"
cargo build --release -q -p teleskill-cli
BIN="$PWD/target/release/teleskill"
WORK="$(mktemp -d)"
NS="tsk-bench-$$"
trap 'ip netns del "$NS" 2>/dev/null || true; rm -rf "$WORK"' EXIT
PREFIX="$(python3 -c 'import lcm, os; print(os.path.dirname(os.path.dirname(os.path.abspath(lcm.__file__))))')"
lcm-gen -c --c-cpath "$WORK" --c-hpath "$WORK" lcm_types/robot_state_t.lcm
cat > "$WORK/bench.c" <<'C'
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include <lcm/lcm.h>
#include "teleskill_robot_state_t.h"
static double now_ns(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec * 1e9 + t.tv_nsec; }
static int cmp(const void *a, const void *b) { double x = *(const double *)a, y = *(const double *)b; return (x > y) - (x < y); }
int main(void) {
    teleskill_robot_state_t s = {0};
    s.utime = 1; s.controller_mode = 2;
    for (int j = 0; j < 7; j++) { double x = j + 1.0; s.q[j] = 0.1 * x; s.q_d[j] = 0.2 * x; s.dq[j] = 0.3 * x;
        s.tau_j[j] = 0.4 * x; s.tau_j_d[j] = 0.5 * x; s.tau_ext_hat[j] = 0.6 * x; }
    for (int j = 0; j < 16; j++) s.o_t_ee[j] = 0.01 * j;
    for (int j = 0; j < 6; j++) s.o_f_ext_hat_k[j] = 0.7 * j;
    static unsigned char buf[4096];
    double samples[200];
    for (int r = -1; r < 200; r++) {
        double t0 = now_ns();
        for (int i = 0; i < 2000; i++) {
            s.utime++;
            /* lcm-gen's generated publish path: size, then encode into a buffer */
            int n = teleskill_robot_state_t_encoded_size(&s);
            if (teleskill_robot_state_t_encode(buf, 0, n, &s) != n) return 1;
            __asm__ volatile("" : : "r"(buf) : "memory");
        }
        if (r >= 0) samples[r] = (now_ns() - t0) / 2000;
    }
    qsort(samples, 200, sizeof(double), cmp);
    printf("encode robot_state_t: %.1f ns (%d bytes)\n", samples[100], teleskill_robot_state_t_encoded_size(&s));
    lcm_t *lcm = lcm_create("udpm://239.255.76.67:7667?ttl=0");
    if (!lcm) return 2;
    int n = 100000;
    double t0 = now_ns();
    for (int i = 0; i < n; i++) { s.utime = i; teleskill_robot_state_t_publish(lcm, "TELESKILL_BENCH", &s); }
    printf("encode+publish robot_state_t: %.0f msg/s\n", n / ((now_ns() - t0) * 1e-9));
    lcm_destroy(lcm);
    return 0;
}
C
cc -O2 -I"$WORK" -I"$PREFIX/include" "$WORK/bench.c" "$WORK/teleskill_robot_state_t.c" "$PREFIX/lib/liblcm.a" \
   -l:libglib-2.0.so.0 -lpthread -o "$WORK/bench_c"
ip netns add "$NS"
ip netns exec "$NS" ip link set lo up
ip netns exec "$NS" ip route add 224.0.0.0/4 dev lo
num() { sed -n "s/^$1: \([0-9.]*\).*/\1/p"; }
# the machine is shared: alternate the two sides ROUNDS times and compare medians
ROUNDS="${ROUNDS:-5}"
CE=(); RE=(); CP=(); RP=()
for r in $(seq "$ROUNDS"); do
  C_OUT="$(ip netns exec "$NS" "$WORK/bench_c")"
  R_OUT="$(ip netns exec "$NS" "$BIN" lcm bench)"
  echo "round $r: C: $(echo "$C_OUT" | tr '\n' ' ')"
  echo "round $r: teleskill: $(echo "$R_OUT" | tr '\n' ' ')"
  CE+=("$(echo "$C_OUT" | num "encode robot_state_t")"); RE+=("$(echo "$R_OUT" | num "encode robot_state_t")")
  CP+=("$(echo "$C_OUT" | num "encode+publish robot_state_t")"); RP+=("$(echo "$R_OUT" | num "encode+publish robot_state_t")")
done
python3 - "${CE[*]}" "${RE[*]}" "${CP[*]}" "${RP[*]}" <<'PY'
import statistics, sys
ce, re, cp, rp = ([float(x) for x in a.split()] for a in sys.argv[1:5])
m = statistics.median
print(f"median encode robot_state_t: teleskill {m(re):.1f} ns, lcm-gen C {m(ce):.1f} ns, ratio {m(re)/m(ce):.2f} (target <= 1.0, goal <= 0.5)")
print(f"median encode+publish: teleskill {m(rp):.0f} msg/s, liblcm C {m(cp):.0f} msg/s, ratio {m(rp)/m(cp):.2f} (target >= 1.0)")
PY
if [ "$STREAM" != "0" ]; then
  ip netns exec "$NS" "$BIN" lcm bench --stream-seconds "$STREAM" | grep "1 kHz stream"
  # the same with the publisher thread on the loop's core (tsk_lcm_publisher_pin_cpu)
  ip netns exec "$NS" "$BIN" lcm bench --stream-seconds "$STREAM" --publisher-cpu same | grep "1 kHz stream"
fi
