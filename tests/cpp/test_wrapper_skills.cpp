// C++ wrapper test of the skills classes: learning options, DmpRollout controls, Sequence,
// BehaviorTree (lambda leaves, exceptions contained), Correction, ForceSkill/ForceDmp,
// SkillLibrary and the coverage plan, with values checked against the equations they implement.
#include <cstring>
#include <teleskill/teleskill.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <vector>

#include <unistd.h>

#include "tsk_check.h"

namespace {

using teleskill::DmpRollout;
using Pose = Eigen::Matrix<double, 7, 1>;

double min_jerk(double s) {
  s = s < 0 ? 0 : (s > 1 ? 1 : s);
  return s * s * s * (10 - 15 * s + 6 * s * s);
}

/// A curved reach with a 60° turn about z: `n` rows over `duration` starting at `s0` of the motion.
teleskill::DemoMatrix demo(int n, double s0 = 0.0, double s1 = 1.0) {
  teleskill::DemoMatrix d(n, 8);
  for (int i = 0; i < n; ++i) {
    const double u = s0 + (s1 - s0) * i / (n - 1), s = min_jerk(u), half = 0.5 * (M_PI / 3) * s;
    d.row(i) << (s1 - s0) * i / (n - 1), 0.4 + 0.25 * s, -0.2 + 0.3 * s, 0.3 + 0.1 * std::sin(M_PI * s), std::cos(half), 0, 0, std::sin(half);
  }
  return d;
}

Pose pose_of(const double* p) { return Eigen::Map<const Pose>(p); }

std::vector<Pose> rollout(const teleskill::Skill& skill, int steps) {
  const tsk_skill_info info = teleskill::skill_info_or_throw(skill);
  DmpRollout d = DmpRollout::create_or_throw(skill, teleskill::dmp_config_default(), pose_of(info.demo_start), pose_of(info.demo_goal));
  const tsk_dmp_input in = DmpRollout::fixed_input(pose_of(info.demo_goal));
  tsk_dmp_output o{};
  int32_t st = 0;
  std::vector<Pose> out;
  for (int k = 0; k < steps; ++k) {
    d.step(skill, in, o, st);
    out.push_back(pose_of(o.pose));
  }
  return out;
}

template <class F>
tsk_status status_of(F&& f) {
  try {
    f();
  } catch (const teleskill::Error& e) {
    return e.status();
  }
  return TSK_OK;
}

}  // namespace

int main() {
  // ---- learning options
  tsk_learn_config lc = teleskill::learn_config_default();
  CHECK(lc.n_basis == 50 && lc.alpha_z == 60.0 && lc.scaling == TSK_SCALING_ROTATION_SCALE);
  lc.n_basis = 30;
  const teleskill::Skill reach = teleskill::fit_skill_or_throw(demo(1001), lc, "reach");
  const tsk_skill_info info = teleskill::skill_info_or_throw(reach);
  CHECK(info.n_basis == 30 && std::abs(info.duration - 1.0) < 1e-12 && info.has_orientation);
  CHECK(teleskill::skill_name(reach) == "reach");
  const std::string long_name(300, 'n');  // longer than any fixed buffer: read through the length query
  CHECK(teleskill::skill_name(teleskill::fit_skill_or_throw(demo(101), lc, long_name)) == long_name);
  tsk_learn_config bad = lc;
  bad.n_basis = 1;
  CHECK(status_of([&] { teleskill::fit_skill_or_throw(demo(1001), bad); }) == TSK_ERR_SKILL_CONFIG);
  CHECK(status_of([&] { teleskill::fit_skill_or_throw(teleskill::DemoMatrix(10, 5), lc); }) == TSK_ERR_SIZE_MISMATCH);

  // ---- rollout controls
  const Pose start = pose_of(info.demo_start), goal = pose_of(info.demo_goal);
  tsk_dmp_config dc = teleskill::dmp_config_default();
  DmpRollout d = DmpRollout::create_or_throw(reach, dc, start, goal);
  tsk_dmp_input in = DmpRollout::fixed_input(goal);
  tsk_dmp_output o{};
  int32_t st = 0;
  for (int k = 0; k < 1000; ++k) d.step(reach, in, o, st);
  // 1000 steps of dt/τ = 1e-3 reach s = 1, where x = exp(−α_x) = 0.01
  CHECK(std::abs(o.canonical_time - 1.0) < 1e-9 && std::abs(o.phase - 0.01) < 1e-9);
  CHECK((pose_of(o.pose).head<3>() - goal.head<3>()).norm() < 1e-3);
  CHECK(d.reset(reach, start, goal) == TSK_OK && d.set_duration(4.0) == TSK_OK);
  for (int k = 0; k < 200; ++k) d.step(reach, in, o, st);
  CHECK(o.tau == 4.0 && std::abs(o.canonical_time - 0.05) < 1e-12 && st == TSK_DMP_RUNNING);
  CHECK(d.set_duration(-1.0) == TSK_ERR_SKILL_CONFIG);
  {
    // the full-pose overload: a zero goal rate is the plain step bit for bit, a NaN rate is refused
    DmpRollout e = DmpRollout::create_or_throw(reach, dc, start, goal), f = DmpRollout::create_or_throw(reach, dc, start, goal);
    tsk_dmp_output oe{}, of{};
    int32_t se = 0, sf = 0;
    bool same = true;
    for (int k = 0; k < 200; ++k) {
      CHECK(e.step(reach, in, DmpRollout::Vector3::Zero(), oe, se) == TSK_OK && f.step(reach, in, of, sf) == TSK_OK);
      same = same && std::memcmp(&oe, &of, sizeof oe) == 0 && se == sf;
    }
    CHECK(same);
    CHECK(e.step(reach, in, DmpRollout::Vector3(0.0, NAN, 0.0), oe, se) == TSK_OK && se == TSK_DMP_NON_FINITE);
  }
  in.tracking_error = NAN;
  const tsk_dmp_output kept = o;
  CHECK(d.step(reach, in, o, st) == TSK_OK && st == TSK_DMP_NON_FINITE && o.canonical_time == kept.canonical_time);
  Pose bad_goal = goal;
  bad_goal(3) = 3.0;
  CHECK(status_of([&] { DmpRollout::create_or_throw(reach, dc, start, bad_goal); }) == TSK_ERR_SKILL_CONFIG);
  // phase stopping halves the advance at α_e ε² = 1
  dc.phase_stop_gain = 400.0;
  DmpRollout slow = DmpRollout::create_or_throw(reach, dc, start, goal);
  in = DmpRollout::fixed_input(goal);
  in.tracking_error = 0.05;
  for (int k = 0; k < 100; ++k) slow.step(reach, in, o, st);
  CHECK(std::abs(o.canonical_time - 0.05) < 1e-12);

  // ---- a rollout belongs to the Skill it was made from; goal and pose may be one object
  {
    const teleskill::Skill other = teleskill::fit_skill_or_throw(demo(1001), lc, "reach");  // same data, another handle
    in = DmpRollout::fixed_input(goal);
    const tsk_dmp_output before = o;
    CHECK(d.step(other, in, o, st) == TSK_ERR_WRONG_MODEL && o.canonical_time == before.canonical_time);
    CHECK(d.reset(other, start, goal) == TSK_ERR_WRONG_MODEL);
    teleskill::Dmp fed, plain;
    CHECK(teleskill::Dmp::create(reach, 1e-3, 0.0, start, goal, fed) == TSK_OK && teleskill::Dmp::create(reach, 1e-3, 0.0, start, goal, plain) == TSK_OK);
    Pose p_fed = goal, p_plain = goal, g_plain = goal;
    Eigen::Matrix<double, 6, 1> tw_fed, tw_plain;
    int32_t st_fed = 0, st_plain = 0;
    bool same = true;
    for (int j = 0; j < 300; ++j) {
      g_plain = p_plain;
      CHECK(fed.step(reach, p_fed, p_fed, tw_fed, st_fed) == TSK_OK);  // the reference fed back as the goal
      CHECK(plain.step(reach, g_plain, p_plain, tw_plain, st_plain) == TSK_OK);
      same &= p_fed == p_plain && tw_fed == tw_plain && st_fed == st_plain;
    }
    CHECK(same && st_fed == TSK_DMP_RUNNING);
    CHECK(fed.step(other, p_fed, p_fed, tw_fed, st_fed) == TSK_ERR_WRONG_MODEL);
  }

  // ---- sequence of the two halves, the first keeping its end velocity
  lc.end_velocity = TSK_END_VELOCITY_FROM_DEMO;
  const teleskill::Skill first = teleskill::fit_skill_or_throw(demo(501, 0.0, 0.5), lc, "first");
  lc.end_velocity = TSK_END_VELOCITY_AUTO;
  const teleskill::Skill second = teleskill::fit_skill_or_throw(demo(501, 0.5, 1.0), lc, "second");
  const tsk_skill_info i1 = teleskill::skill_info_or_throw(first), i2 = teleskill::skill_info_or_throw(second);
  teleskill::Sequence seq = teleskill::Sequence::create_or_throw(
      {&first, &second}, {teleskill::Sequence::item(0, pose_of(i1.demo_goal)), teleskill::Sequence::item(1, pose_of(i2.demo_goal))}, pose_of(i1.demo_start));
  size_t current = 0, switched = 0;
  Eigen::Vector3d v_junction = Eigen::Vector3d::Zero(), v_next = Eigen::Vector3d::Zero();
  int k = 0;
  for (k = 1; k < 3000; ++k) {
    seq.step(o, st, current);
    if (current == 1 && switched == 0) {
      switched = static_cast<size_t>(k);
      v_junction = Eigen::Map<const Eigen::Vector3d>(o.twist);
    } else if (switched && static_cast<size_t>(k) == switched + 1) {
      v_next = Eigen::Map<const Eigen::Vector3d>(o.twist);
    }
    if (st == TSK_SEQUENCE_FINISHED) break;
  }
  CHECK(switched >= 500 && switched <= 502 && seq.current() == 1 && st == TSK_SEQUENCE_FINISHED);
  CHECK((v_junction - Eigen::Map<const Eigen::Vector3d>(i1.demo_goal_velocity)).norm() < 0.01 && (v_next - v_junction).norm() < 0.02 &&
        v_junction.norm() > 0.5);
  CHECK((pose_of(o.pose).head<3>() - pose_of(i2.demo_goal).head<3>()).norm() < 2e-3);
  CHECK(status_of([&] { teleskill::Sequence::create_or_throw({&first}, {teleskill::Sequence::item(1, goal)}, start); }) == TSK_ERR_INVALID_PARAMETER);
  CHECK(seq.restart(pose_of(i1.demo_start)) == TSK_OK && seq.current() == 0);

  // ---- behaviour tree: Fallback[Condition 0, Sequence[Action 0, Action 1]]
  using BT = teleskill::BehaviorTree;
  BT tree = BT::create_or_throw({BT::composite(TSK_BT_FALLBACK, 0, 2), BT::leaf(TSK_BT_CONDITION, 0), BT::composite(TSK_BT_SEQUENCE, 2, 2),
                                 BT::leaf(TSK_BT_ACTION, 0), BT::leaf(TSK_BT_ACTION, 1)},
                                {1, 2, 3, 4});
  int done = 0, calls = 0;
  std::string order;
  auto leaves = [&](uint16_t id, tsk_bt_node_kind kind) -> tsk_bt_status {
    ++calls;
    order += (kind == TSK_BT_CONDITION ? 'c' : 'a') + std::to_string(id);
    if (kind == TSK_BT_CONDITION) return done ? TSK_BT_SUCCESS : TSK_BT_FAILURE;
    if (id == 1) {
      done = 1;
      return TSK_BT_SUCCESS;
    }
    return calls % 2 == 0 ? TSK_BT_SUCCESS : TSK_BT_RUNNING;
  };
  tsk_bt_status r = TSK_BT_FAILURE;
  CHECK(tree.tick(leaves, r) == TSK_OK && r == TSK_BT_SUCCESS && order == "c0a0a1");
  order.clear();
  CHECK(tree.tick(leaves, r) == TSK_OK && r == TSK_BT_SUCCESS && order == "c0");  // the condition now holds
  auto thrower = [](uint16_t, tsk_bt_node_kind) -> int32_t { throw std::runtime_error("sensor lost"); };
  r = TSK_BT_RUNNING;
  CHECK(tree.tick(thrower, r) == TSK_ERR_BT_LEAF && r == TSK_BT_RUNNING);
  CHECK(status_of([] { BT::create_or_throw({BT::composite(TSK_BT_SEQUENCE, 0, 1)}, {0}); }) == TSK_ERR_SKILL_CONFIG);  // its own child
  CHECK(tree.reset() == TSK_OK);
  // bool leaves: true is SUCCESS, false FAILURE (as in the Python binding)
  int bool_calls = 0;
  auto holds = [&](uint16_t, tsk_bt_node_kind) {
    ++bool_calls;
    return true;
  };
  CHECK(tree.tick(holds, r) == TSK_OK && r == TSK_BT_SUCCESS && bool_calls == 1);  // the condition holds
  bool_calls = 0;
  auto fails = [&](uint16_t, tsk_bt_node_kind) {
    ++bool_calls;
    return false;
  };
  CHECK(tree.tick(fails, r) == TSK_OK && r == TSK_BT_FAILURE && bool_calls == 2);  // condition, then action 0 fails the sequence
  CHECK(tree.reset() == TSK_OK);

  // ---- correction: hold z 1 cm off the path, learn H, fold
  tsk_correction_config cc = teleskill::correction_config_default();
  cc.dof_mask = 0x04;
  teleskill::Correction corr = teleskill::Correction::create_or_throw(reach, cc);
  CHECK(corr.mode() == TSK_CORRECTION_AUTONOMOUS && corr.set_mode(TSK_CORRECTION_ACTIVE) == TSK_OK && corr.mode() == TSK_CORRECTION_ACTIVE);
  tsk_correction_state s{};
  CHECK(corr.input(teleskill::Correction::Vector6::Constant(2.0), 1e-3, s) == TSK_OK && s.accel[0] == 2.0 && std::abs(s.offset[0] - 2e-6) < 1e-18);
  tsk_correction_state sample{};
  sample.offset[2] = 0.01;
  for (int rep = 0; rep < 3; ++rep)
    for (int j = 0; j <= 1000; ++j) corr.update(std::exp(-std::log(100.0) * j / 1000.0), 1.0, sample);
  teleskill::Correction::Vector6 h;
  CHECK(corr.eval(0.3, h) == TSK_OK && std::abs(h(2) + 9.0) < 0.15 && h(0) == 0.0);  // −α_z β_z δy = −9
  const teleskill::Skill corrected = corr.fold_or_throw(nullptr, "reach_corrected");
  CHECK(teleskill::skill_name(corrected) == "reach_corrected");
  const std::vector<Pose> p0 = rollout(reach, 600), p1 = rollout(corrected, 600);
  CHECK(std::abs((p1[500] - p0[500])(2) - 0.01) < 1e-3 && std::abs((p1[500] - p0[500])(0)) < 1e-12);

  // ---- force DMP: a 1-D fit equals the first component of a 2-D fit (each component is fitted
  // and rolled out on its own, whatever the others hold)
  const int n = 801;
  teleskill::ForceSkill<1>::Samples f1(n, 1);
  teleskill::ForceSkill<2>::Samples f2(n, 2);
  for (int i = 0; i < n; ++i) {
    const double t = i * 1e-3;
    f1(i, 0) = f2(i, 0) = -12.0 * min_jerk(t / 0.3) * (1.0 - min_jerk((t - 0.6) / 0.2));
    f2(i, 1) = 3.0 * std::sin(4.0 * t);
  }
  const auto fs1 = teleskill::ForceSkill<1>::fit_or_throw(f1, 1e-3, 40);
  const auto fs2 = teleskill::ForceSkill<2>::fit_or_throw(f2, 1e-3, 40);
  tsk_force_skill_info fi{};
  CHECK(fs2.info(fi) == TSK_OK && fi.dims == 2 && fi.n_basis == 40 && std::abs(fi.duration - 0.8) < 1e-12);
  auto fd1 = teleskill::ForceDmp<1>::create_or_throw(fs1, 1e-3);
  auto fd2 = teleskill::ForceDmp<2>::create_or_throw(fs2, 1e-3);
  teleskill::ForceDmp<1>::Vector w1;
  teleskill::ForceDmp<2>::Vector w2;
  double s1 = 0, s2 = 0, max_err = 0;
  bool identical = true;
  for (int i = 1; i < n; ++i) {
    fd1.step(w1, s1);
    fd2.step(w2, s2);
    identical &= w1(0) == w2(0);
    max_err = std::max(max_err, std::abs(w1(0) - f1(i, 0)));
  }
  // reproduction within 0.2 N of the 12 N press (measured 0.13 N with 40 basis functions)
  CHECK(identical && max_err < 0.2 && std::abs(s1 - 1.0) < 1e-9);
  CHECK(fd1.reset(teleskill::ForceDmp<1>::Vector::Zero(), teleskill::ForceDmp<1>::Vector::Constant(-4.0)) == TSK_OK);
  for (int i = 0; i < 2000; ++i) fd1.step(w1, s1);
  CHECK(std::abs(w1(0) + 4.0) < 1e-3);
  CHECK(status_of([&] { teleskill::ForceSkill<2>::fit_or_throw(f2.topRows(3), 1e-3); }) == TSK_ERR_SKILL_CONFIG);

  // ---- library
  const std::string path = "teleskill_test_wrapper_skills_library_" + std::to_string(static_cast<long>(getpid())) + ".json";
  teleskill::SkillLibrary lib = teleskill::SkillLibrary::create_or_throw();
  CHECK(lib.insert(reach) == TSK_OK && lib.insert(corrected) == TSK_OK && lib.insert(first, "approach") == TSK_OK);
  CHECK(lib.size() == 3 && lib.names() == (std::vector<std::string>{"approach", "reach", "reach_corrected"}));
  {
    CHECK(lib.insert(reach, long_name) == TSK_OK);
    const std::vector<std::string> names = lib.names();
    CHECK(names.size() == 4 && names[1] == long_name && lib.remove(long_name) == TSK_OK);  // byte order: "approach" < "nnn…" < "reach"
  }
  CHECK(lib.save(path) == TSK_OK);
  const teleskill::SkillLibrary back = teleskill::SkillLibrary::load_or_throw(path);
  const teleskill::Skill again = back.get_or_throw("reach_corrected");
  const std::vector<Pose> p2 = rollout(again, 600);
  CHECK(p2[599] == p1[599] && p2[300] == p1[300]);  // bit-identical after a file round trip
  CHECK(status_of([&] { back.get_or_throw("missing"); }) == TSK_ERR_SKILL_NOT_FOUND);
  CHECK(reach.save(path) == TSK_OK);  // a skill file is not a library file
  std::string message;
  try {
    teleskill::SkillLibrary::load_or_throw(path);
  } catch (const teleskill::Error& e) {
    message = e.what();
    CHECK(e.status() == TSK_ERR_SKILL_FILE);
  }
  CHECK(message.find("teleskill-skill-library") != std::string::npos);
  std::remove(path.c_str());

  // ---- coverage plan (thesis §7.5.5 board, 2 cm roller)
  Eigen::Matrix<double, 4, 3, Eigen::RowMajor> v;
  v << 0.36, -0.14, 0.38, 0.37, 0.01, 0.42, 0.50, 0.0, 0.42, 0.50, -0.18, 0.38;
  const teleskill::CoveragePlan plan = teleskill::coverage_plan_or_throw(v, 0.02, 0.03, 0.01);
  CHECK(plan.strips.size() == 8 && plan.transitions.size() == 7 && std::abs(plan.normal.norm() - 1.0) < 1e-12);
  const Eigen::Vector3d lifted = plan.strips[0].second.head<3>() + 0.03 * plan.normal;
  CHECK((plan.transitions[0].lift.head<3>() - lifted).norm() < 1e-12 && plan.transitions[0].next_start == plan.strips[1].first);
  Eigen::Matrix<double, 4, 3, Eigen::RowMajor> line;
  line << 0, 0, 0, 1, 0, 0, 2, 0, 0, 3, 0, 0;
  CHECK(status_of([&] { teleskill::coverage_plan_or_throw(line, 0.1, 0.0, 0.01); }) == TSK_ERR_SKILL_GEOMETRY);

  return tsk_check_summary();
}
