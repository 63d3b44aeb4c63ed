// The C++ wrapper of the policy runtime: teleskill::Policy on the Chapter 8 toy model against the
// waypoints computed from onnxruntime's output (cases.txt made by the c_abi_policy_cases fixture),
// and teleskill::PolicyExecutor following a submitted chunk, refusing a jump, owning a moved policy.
#include <teleskill/teleskill.hpp>

#include <cmath>
#include <fstream>
#include <string>
#include <vector>

#include "tsk_check.h"

int main(int argc, char** argv) {
  if (argc < 2) return 2;
  const std::string dir = argv[1];
  std::ifstream f(dir + "/cases.txt");
  int k = 0, n = 0;
  f >> k >> n;
  CHECK(k > 0 && n == 10);
  std::vector<double> pose(7), force(6), want(7 * n);
  std::vector<float> image(64 * 64);
  for (auto& v : pose) f >> v;
  for (auto& v : force) f >> v;
  for (auto& v : image) f >> v;
  for (auto& v : want) f >> v;
  CHECK(f.good());

  teleskill::Policy pol = teleskill::Policy::load_or_throw(dir + "/model.onnx", dir + "/spec.json");
  tsk_policy_info info{};
  CHECK(pol.info(info) == TSK_OK && info.steps == 10 && info.image_len == image.size());
  tsk_policy_observation obs{};
  for (int i = 0; i < 3; ++i) obs.position[i] = pose[i];
  for (int i = 0; i < 4; ++i) obs.orientation[i] = pose[3 + i];
  for (int i = 0; i < 6; ++i) obs.wrench[i] = force[i];
  tsk_policy_action a{};
  CHECK(pol.infer(obs, image, a) == TSK_OK && a.len == 10);
  double worst = 0.0;
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < 3; ++j) worst = std::fmax(worst, std::fabs(a.waypoints[i].position[j] - want[7 * i + j]));
    double dp = 0, dm = 0;
    for (int j = 0; j < 4; ++j) {
      dp = std::fmax(dp, std::fabs(a.waypoints[i].orientation[j] - want[7 * i + 3 + j]));
      dm = std::fmax(dm, std::fabs(a.waypoints[i].orientation[j] + want[7 * i + 3 + j]));
    }
    worst = std::fmax(worst, std::fmin(dp, dm));
  }
  CHECK(worst <= 1e-5);
  bool threw = false;
  try {
    teleskill::Policy::load_or_throw(dir + "/missing.onnx", dir + "/spec.json");
  } catch (const teleskill::Error&) {
    threw = true;
  }
  CHECK(threw);

  teleskill::PolicyExecutor::Pose start;
  start << 0.4, 0.0, 0.4, 0.0, 1.0, 0.0, 0.0;
  auto cfg = teleskill::PolicyExecutor::default_config(0.05, 10);
  auto ex = teleskill::PolicyExecutor::create_or_throw(cfg, start);
  tsk_policy_action chunk{};
  chunk.period = 0.05;
  chunk.len = 10;
  for (int i = 0; i < 10; ++i) {
    chunk.waypoints[i].position[0] = 0.4 + 0.001 * (i + 1);
    chunk.waypoints[i].position[2] = 0.4;
    chunk.waypoints[i].orientation[1] = 1.0;
  }
  CHECK(ex.check_action(chunk) == TSK_OK);
  CHECK(ex.submit(chunk) == TSK_OK);
  tsk_policy_observation o{};
  o.position[0] = 0.4;
  o.position[2] = 0.4;
  o.orientation[1] = 1.0;
  tsk_policy_reference r{};
  for (int t = 0; t < 300; ++t) {
    o.time = t * 0.001;
    if (t > 0 && t % 50 == 0) {
      // the policy answers every period (else the watchdog holds after 3 periods): the same
      // 1 mm-per-period ramp, continued from where this period's waypoint is
      tsk_policy_action next = chunk;
      next.observation_time = o.time;
      for (int i = 0; i < 10; ++i) next.waypoints[i].position[0] = 0.4 + 0.001 * (t / 50 + i + 1);
      CHECK(ex.submit(next) == TSK_OK);
    }
    CHECK(ex.step(o, 0.001, r) == TSK_OK);
  }
  // the goal is the ramp at 0.3 s (0.4 + 0.02 m/s · 0.3 s); the reference trails it by the
  // bridge's v/k (0.25 s at gain 4 /s) and moves the ramp's way
  CHECK(r.status == TSK_POLICY_FOLLOWING && std::fabs(r.goal_position[0] - 0.406) < 0.0011);
  CHECK(r.position[0] > 0.4 + 0.0005 && r.position[0] < r.goal_position[0] && r.velocity[0] > 0.005);
  tsk_policy_action jump = chunk;
  jump.waypoints[0].position[0] += 0.2;
  CHECK(ex.check_action(jump) == TSK_ERR_POLICY_REFUSED);
  CHECK(ex.start(pol) == TSK_OK);
  CHECK(pol.get() == nullptr);            // moved into the executor's thread
  CHECK(ex.start(pol) == TSK_ERR_NULL_POINTER);
  tsk_policy_counters c{};
  CHECK(ex.counters(c) == TSK_OK && c.accepted == 6 && c.submitted == 6);
  return tsk_check_summary();
}
