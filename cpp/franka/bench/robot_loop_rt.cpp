// 1 kHz timing harness of the robot loop core (tsk_robot_step through teleskill::RobotLoop), the
// shape of a libfranka control thread without the robot: an absolute-deadline loop
// (clock_nanosleep, TIMER_ABSTIME, CLOCK_MONOTONIC) that wakes every 1 ms, steps the core on the
// state of the built-in FR3 simulator (the plant; it adds gravity itself, like the Franka) and
// steps the plant with the torque. Real-time set-up as libfranka's RealtimeConfig::kEnforce
// asks for it: SCHED_FIFO (priority 80, as libfranka's setCurrentThreadToHighestSchedulerPriority
// picks the maximum) and mlockall — where the kernel / container refuses, the harness says so and
// runs on SCHED_OTHER instead. By default it starts a CPU-burning child process (the "other core
// busy" condition) and pins itself to the last CPU.
//
//   bench_robot_loop_rt [--seconds S] [--no-burner] [--no-fifo]
//
// Prints median / p99 / p99.9 / max over every cycle of: the core's compute time (wall time
// around tsk_robot_step, and the core's own compute_ns), the simulator step, the wake-up period
// (time between two wake-ups; 1000 µs ideal) and the wake-up latency (wake-up − deadline), and
// the count of periods above 1.5 ms and 2 ms. Samples are preallocated; nothing allocates in the loop.
#include <teleskill/teleskill.hpp>

#include <Eigen/Geometry>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include <sched.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/utsname.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

using Vector4 = Eigen::Matrix<double, 4, 1>;
using Vector7 = Eigen::Matrix<double, 7, 1>;

static int64_t now_ns() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return int64_t(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

static void add_ns(timespec& t, int64_t ns) {
  t.tv_nsec += ns;
  while (t.tv_nsec >= 1000000000) {
    t.tv_nsec -= 1000000000;
    ++t.tv_sec;
  }
}

static void row(const char* name, std::vector<double>& v) {
  std::sort(v.begin(), v.end());
  auto pct = [&](double p) { return v[std::min(v.size() - 1, size_t(p / 100.0 * double(v.size() - 1) + 0.5))]; };
  std::printf("| %s | %.1f | %.1f | %.1f | %.1f | %zu |\n", name, pct(50), pct(99), pct(99.9), v.back(), v.size());
}

int main(int argc, char** argv) {
  double seconds = 60.0;
  bool burner = true, fifo = true;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--seconds" && i + 1 < argc) {
      seconds = std::atof(argv[++i]);
    } else if (a == "--no-burner") {
      burner = false;
    } else if (a == "--no-fifo") {
      fifo = false;
    } else if (a == "-h" || a == "--help") {
      std::printf("usage: %s [--seconds S] [--no-burner] [--no-fifo]\n", argv[0]);
      return 0;
    } else {
      std::fprintf(stderr, "unknown argument %s (accepted: --seconds S, --no-burner, --no-fifo)\n", a.c_str());
      return 2;
    }
  }
  if (!(seconds > 0.0 && seconds <= 3600.0)) {
    std::fprintf(stderr, "--seconds must be in (0, 3600]\n");
    return 2;
  }
  const long cycles = long(seconds * 1000.0);
  const long ncpu = sysconf(_SC_NPROCESSORS_ONLN);

  // ---- set-up (everything allocated here, before the loop)
  teleskill::Model model = teleskill::fr3_model_or_throw();
  const Vector7 q0 = (Vector7() << 0.0, -M_PI / 4, 0.0, -3 * M_PI / 4, 0.0, M_PI / 2, M_PI / 4).finished();
  teleskill::Simulator sim = teleskill::Simulator::create_or_throw(model, q0);
  teleskill::RobotLoop core = teleskill::RobotLoop::create_or_throw(model);
  std::vector<double> compute(cycles), compute_core(cycles), plant(cycles), period(cycles), latency(cycles);

  // ---- the real-time set-up libfranka's kEnforce would need, reported as it goes
  // (libfranka's kEnforce checks for a PREEMPT_RT kernel: /sys/kernel/realtime = 1)
  utsname un{};
  uname(&un);
  bool rt_kernel = false;
  if (FILE* f = std::fopen("/sys/kernel/realtime", "r")) {
    rt_kernel = std::fgetc(f) == '1';
    std::fclose(f);
  }
  std::printf("kernel %s %s: %s\n", un.release, un.version,
              rt_kernel ? "PREEMPT_RT (/sys/kernel/realtime = 1)" : "not PREEMPT_RT (no /sys/kernel/realtime = 1): libfranka's RealtimeConfig::kEnforce would refuse it");
  const bool locked = mlockall(MCL_CURRENT | MCL_FUTURE) == 0;
  const int mlock_errno = locked ? 0 : errno;
  std::string sched = "SCHED_OTHER";
  if (fifo) {
    sched_param sp{};
    sp.sched_priority = std::min(80, sched_get_priority_max(SCHED_FIFO));
    if (sched_setscheduler(0, SCHED_FIFO, &sp) == 0) {
      sched = "SCHED_FIFO priority " + std::to_string(sp.sched_priority);
    } else {
      const int e = errno;
      rlimit rl{};
      getrlimit(RLIMIT_RTPRIO, &rl);
      std::printf("SCHED_FIFO refused: %s (errno %d; RLIMIT_RTPRIO %ld): falling back to SCHED_OTHER\n", std::strerror(e), e, long(rl.rlim_cur));
      sched = "SCHED_OTHER (SCHED_FIFO refused)";
    }
  }
  if (!locked) std::printf("mlockall refused: %s: pages may fault in the loop\n", std::strerror(mlock_errno));
  int pinned = -1;
  if (ncpu >= 2) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(int(ncpu - 1), &set);
    if (sched_setaffinity(0, sizeof set, &set) == 0) pinned = int(ncpu - 1);
  }
  pid_t burn = -1;
  if (burner) {
    burn = fork();
    if (burn == 0) {
      // the child: SCHED_OTHER, on the other CPUs, burning until killed
      sched_param sp{};
      sched_setscheduler(0, SCHED_OTHER, &sp);
      if (ncpu >= 2) {
        cpu_set_t set;
        CPU_ZERO(&set);
        for (long c = 0; c < ncpu - 1; ++c) CPU_SET(int(c), &set);
        sched_setaffinity(0, sizeof set, &set);
      }
      volatile double x = 1.0;
      for (;;) x = x * 1.0000001 + 1e-9;
    }
  }

  // ---- the loop: hold, then a 5 cm impedance target every 2 s (back and forth)
  tsk_control_input in{};
  sim.state(in);
  Eigen::Matrix4d t;
  sim.tip_pose(t);
  tsk_robot_state state = teleskill::robot_state(in.time, q0, Vector7::Zero(), Vector7::Zero(), t);
  core.start(state);
  const Eigen::Vector3d p0 = t.block<3, 1>(0, 3);
  const Eigen::Quaterniond o(Eigen::Matrix3d(t.block<3, 3>(0, 0)));
  const Vector4 o0(o.w(), o.x(), o.y(), o.z());
  tsk_robot_output out{};
  Vector7 tau = Vector7::Zero();
  long over_1_5 = 0, over_2 = 0, errors = 0;
  timespec deadline;
  clock_gettime(CLOCK_MONOTONIC, &deadline);
  add_ns(deadline, 1000000);
  int64_t last_wake = 0;
  for (long k = 0; k < cycles; ++k) {
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &deadline, nullptr) == EINTR) {
    }
    const int64_t wake = now_ns();
    latency[k] = double(wake - (int64_t(deadline.tv_sec) * 1000000000 + deadline.tv_nsec)) / 1e3;
    period[k] = k == 0 ? 1000.0 : double(wake - last_wake) / 1e3;
    over_1_5 += period[k] > 1500.0;
    over_2 += period[k] > 2000.0;
    last_wake = wake;
    add_ns(deadline, 1000000);

    if (k % 2000 == 1000) {
      const double side = (k / 2000) % 2 == 0 ? 0.05 : 0.0;
      core.set_impedance_target(p0 + Eigen::Vector3d(side, 0.0, 0.0), o0);
    }
    sim.state(in);
    sim.tip_pose(t);
    state.time = in.time;
    std::copy(in.q, in.q + 7, state.q);
    std::copy(in.dq, in.dq + 7, state.dq);
    std::copy(tau.data(), tau.data() + 7, state.tau_J_d);
    std::copy(t.data(), t.data() + 16, state.O_T_EE);
    const int64_t a = now_ns();
    errors += core.step(state, out) != TSK_OK;
    const int64_t b = now_ns();
    tau = teleskill::RobotLoop::torque(out);
    errors += sim.step(tau) != TSK_OK;
    const int64_t c = now_ns();
    compute[k] = double(b - a) / 1e3;
    compute_core[k] = double(out.compute_ns) / 1e3;
    plant[k] = double(c - b) / 1e3;
  }
  if (burn > 0) {
    kill(burn, SIGKILL);
    waitpid(burn, nullptr, 0);
  }
  std::printf("\n### C++ 1 kHz harness (cpp/franka/bench/robot_loop_rt.cpp): %.0f s, %s kernel, %s, mlockall %s, pinned to CPU %d of %ld, %s\n",
              seconds, rt_kernel ? "PREEMPT_RT" : "non-RT", sched.c_str(), locked ? "ok" : "refused", pinned, ncpu,
              burner ? "CPU burner on the other core(s)" : "no burner");
  std::printf("| quantity [µs] | median | p99 | p99.9 | max | n |\n|---|---|---|---|---|---|\n");
  row("tsk_robot_step (wall, around the call)", compute);
  row("tsk_robot_step (the core's compute_ns)", compute_core);
  row("plant: tsk_simulator_step", plant);
  row("wake-up period (1000 ideal)", period);
  row("wake-up latency (wake-up − deadline)", latency);
  std::printf("periods > 1.5 ms: %ld, > 2 ms: %ld; step errors %ld; final phase %d, tracking error %.2e m\n", over_1_5, over_2, errors, out.phase,
              out.tracking_error);
  return errors == 0 && out.phase == TSK_ROBOT_RUNNING ? 0 : 1;
}
