// C++ wrapper test: dynamics through teleskill.hpp against KDL (kdl_parser + urdfdom) on the
// same URDF — the Panda without its finger links (KDL chains drop tree branches), chain
// panda_link0 → panda_hand. Also checks the wrapper's error handling. Prints "N passed, N failed".
#include <teleskill/teleskill.hpp>

#include <kdl/chaindynparam.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainjnttojacsolver.hpp>
#include <kdl_parser/kdl_parser.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <sstream>
#include <string>

#include "tsk_check.h"

// Removes every <link>/<joint> element whose name contains "finger".
static std::string strip_fingers(std::string text) {
  for (const char* tag : {"link", "joint"}) {
    const std::string open = std::string("<") + tag + " name=\"";
    const std::string close = std::string("</") + tag + ">";
    size_t pos = 0;
    while ((pos = text.find(open, pos)) != std::string::npos) {
      size_t name_end = text.find('"', pos + open.size());
      std::string name = text.substr(pos + open.size(), name_end - pos - open.size());
      size_t end = text.find(close, pos);
      if (name.find("finger") != std::string::npos && end != std::string::npos) {
        text.erase(pos, end + close.size() - pos);
      } else {
        pos = name_end;
      }
    }
  }
  return text;
}

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: test_wrapper_kdl panda.urdf\n");
    return 2;
  }
  std::ifstream in(argv[1]);
  std::stringstream buf;
  buf << in.rdbuf();
  const std::string urdf = strip_fingers(buf.str());
  CHECK(urdf.find("finger") == std::string::npos || urdf.find("<link name=\"panda_leftfinger\"") == std::string::npos);

  teleskill::Model model;
  CHECK(teleskill::Model::from_urdf_string(urdf, "panda_hand", {}, model) == TSK_OK);
  CHECK(model.nq() == 7);
  auto dyn = teleskill::Dynamics<7>::create_or_throw(model);

  KDL::Tree tree;
  CHECK(kdl_parser::treeFromString(urdf, tree));
  KDL::Chain chain;
  CHECK(tree.getChain("panda_link0", "panda_hand", chain));
  KDL::ChainDynParam kdl_dyn(chain, KDL::Vector(0, 0, -9.81));
  KDL::ChainJntToJacSolver kdl_jac(chain);
  KDL::ChainFkSolverPos_recursive kdl_fk(chain);

  std::mt19937 rng(42);
  const double lo[7] = {-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973};
  const double hi[7] = {2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973};
  double worst_m = 0, worst_g = 0, worst_c = 0, worst_j = 0, worst_t = 0;
  for (int trial = 0; trial < 50; ++trial) {
    Eigen::Matrix<double, 7, 1> q, dq;
    KDL::JntArray kq(7), kdq(7), kg(7), kc(7);
    for (int i = 0; i < 7; ++i) {
      q[i] = std::uniform_real_distribution<double>(lo[i], hi[i])(rng);
      dq[i] = std::uniform_real_distribution<double>(-2.0, 2.0)(rng);
      kq(i) = q[i];
      kdq(i) = dq[i];
    }
    CHECK(dyn.pipeline(model, q, dq) == TSK_OK);
    Eigen::Matrix<double, 7, 7> M;
    Eigen::Matrix<double, 7, 1> g, c;
    Eigen::Matrix<double, 6, 7> J;
    Eigen::Matrix4d T;
    CHECK(dyn.mass_matrix(M) == TSK_OK && dyn.gravity(g) == TSK_OK && dyn.coriolis(c) == TSK_OK);
    CHECK(dyn.jacobian_base(J) == TSK_OK && dyn.tip_pose(T) == TSK_OK);

    KDL::JntSpaceInertiaMatrix kM(7);
    KDL::Jacobian kJ(7);
    KDL::Frame kT;
    kdl_dyn.JntToMass(kq, kM);
    kdl_dyn.JntToGravity(kq, kg);
    kdl_dyn.JntToCoriolis(kq, kdq, kc);
    kdl_jac.JntToJac(kq, kJ);
    kdl_fk.JntToCart(kq, kT);
    for (int r = 0; r < 7; ++r) {
      for (int k = 0; k < 7; ++k) worst_m = std::fmax(worst_m, std::fabs(M(r, k) - kM(r, k)));
      worst_g = std::fmax(worst_g, std::fabs(g[r] - kg(r)));
      worst_c = std::fmax(worst_c, std::fabs(c[r] - kc(r)));
    }
    for (int r = 0; r < 6; ++r)
      for (int k = 0; k < 7; ++k) worst_j = std::fmax(worst_j, std::fabs(J(r, k) - kJ(r, k)));
    for (int r = 0; r < 3; ++r) {
      worst_t = std::fmax(worst_t, std::fabs(T(r, 3) - kT.p(r)));
      for (int k = 0; k < 3; ++k) worst_t = std::fmax(worst_t, std::fabs(T(r, k) - kT.M(r, k)));
    }
  }
  std::printf("worst |teleskill - KDL|: M %.2e g %.2e c %.2e J %.2e T %.2e\n", worst_m, worst_g, worst_c, worst_j, worst_t);
  CHECK(worst_m <= 1e-12 && worst_g <= 1e-12 && worst_c <= 1e-12 && worst_j <= 1e-12 && worst_t <= 1e-12);

  // error handling through the wrapper
  Eigen::Matrix<double, 7, 1> qbad = Eigen::Matrix<double, 7, 1>::Zero();
  qbad[2] = std::nan("");
  CHECK(dyn.pipeline(model, qbad, Eigen::Matrix<double, 7, 1>::Zero()) == TSK_ERR_NON_FINITE);
  bool threw = false;
  try {
    dyn.pipeline_or_throw(model, qbad, Eigen::Matrix<double, 7, 1>::Zero());
  } catch (const teleskill::Error& e) {
    threw = e.status() == TSK_ERR_NON_FINITE;
  }
  CHECK(threw);
  threw = false;
  try {
    teleskill::Model::from_urdf_file_or_throw("/nonexistent.urdf", "x");
  } catch (const teleskill::Error& e) {
    threw = e.status() == TSK_ERR_IO && std::string(e.what()).find("/nonexistent.urdf") != std::string::npos;
  }
  CHECK(threw);
  teleskill::Dynamics<6> wrong;
  CHECK(teleskill::Dynamics<6>::create(model, wrong) == TSK_ERR_SIZE_MISMATCH);
  // the dynamic-size path agrees with the fixed one
  auto dyn_n = teleskill::Dynamics<>::create_or_throw(model);
  Eigen::VectorXd q = Eigen::VectorXd::Constant(7, 0.2), dq = Eigen::VectorXd::Constant(7, 0.1);
  CHECK(dyn_n.pipeline(model, q, dq) == TSK_OK);
  Eigen::Matrix<double, 6, 6> lam_n, lam_7;
  CHECK(dyn_n.task_inertia(lam_n) == TSK_OK);
  Eigen::VectorXd g_n;
  CHECK(dyn_n.gravity(g_n) == TSK_OK && g_n.size() == 7);
  Eigen::Matrix<double, 7, 1> g7;
  CHECK(dyn.pipeline(model, q, dq) == TSK_OK && dyn.gravity(g7) == TSK_OK);
  CHECK((g7 - g_n).cwiseAbs().maxCoeff() == 0.0);
  CHECK(dyn.task_inertia(lam_7) == TSK_OK && (lam_7 - lam_n).cwiseAbs().maxCoeff() == 0.0);
  // the other RAII wrappers: filters, skills, controller
  teleskill::FtFilter ft;
  teleskill::FtFilter::Vector6 q6 = teleskill::FtFilter::Vector6::Constant(1e-4), r6 = teleskill::FtFilter::Vector6::Constant(1e-2);
  CHECK(teleskill::FtFilter::create(1e-3, q6, r6, 1.0, 0.0, ft) == TSK_OK);
  teleskill::FtFilter::Vector6 z = teleskill::FtFilter::Vector6::Constant(2.0), est;
  int32_t sample = -1;
  for (int k = 0; k < 300; ++k) CHECK(ft.step(z, est, sample) == TSK_OK && sample == 0);
  CHECK((est - z).cwiseAbs().maxCoeff() < 1e-2);
  teleskill::Skill skill;
  CHECK(teleskill::Skill::load("/nonexistent/skill.json", skill) == TSK_ERR_IO);
  threw = false;
  try {
    teleskill::Skill::load_or_throw("/nonexistent/skill.json");
  } catch (const teleskill::Error& e) {
    threw = e.status() == TSK_ERR_IO;
  }
  CHECK(threw);
  auto panda = teleskill::Model::panda_or_throw();
  auto ctrl = teleskill::Controller::create_or_throw(panda);
  CHECK(ctrl.set_stiffness(teleskill::FtFilter::Vector6::Constant(-1.0)) == TSK_ERR_CONFIG);
  teleskill::Controller wrong_ctrl;
  CHECK(teleskill::Controller::create(model, wrong_ctrl) == TSK_OK);  // the finger-less Panda is 7-DoF too
  return tsk_check_summary();
}
