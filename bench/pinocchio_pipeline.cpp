// Pinocchio's own dynamics pipeline on the Panda, for the side-by-side benchmark
// (bench/dynamics_vs_pinocchio.sh). Same pose and velocity as `teleskill bench dynamics`.
// Prints one JSON object of median nanoseconds per call.
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/model.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/parsers/urdf.hpp>

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <vector>

using Clock = std::chrono::steady_clock;

template <class F>
double median_ns(F&& f, int rounds = 200, int batch = 2000) {
  for (int i = 0; i < batch; ++i) f();
  std::vector<double> samples;
  for (int r = 0; r < rounds; ++r) {
    auto t0 = Clock::now();
    for (int i = 0; i < batch; ++i) f();
    samples.push_back(std::chrono::duration<double, std::nano>(Clock::now() - t0).count() / batch);
  }
  std::sort(samples.begin(), samples.end());
  return samples[samples.size() / 2];
}

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: pinocchio_pipeline panda.urdf\n");
    return 2;
  }
  pinocchio::Model full;
  pinocchio::urdf::buildModel(argv[1], full);
  std::vector<pinocchio::JointIndex> locked = {full.getJointId("panda_finger_joint1"), full.getJointId("panda_finger_joint2")};
  pinocchio::Model model = pinocchio::buildReducedModel(full, locked, pinocchio::neutral(full));
  pinocchio::Data data(model);
  const auto fid = model.getFrameId("panda_link8");
  Eigen::VectorXd q(7), v(7);
  q << 0.3, -0.5, 0.2, -2.0, 0.4, 1.6, 0.7;
  v << 0.2, -0.3, 0.1, 0.4, -0.2, 0.5, -0.1;
  Eigen::Matrix<double, 6, Eigen::Dynamic> Jd(6, 7);
  Eigen::Matrix<double, 6, 7> J;
  Eigen::Matrix<double, 7, 7> M, Nt;
  Eigen::Matrix<double, 7, 6> MinvJt, Jbar;
  Eigen::Matrix<double, 6, 6> Lambda;
  Eigen::Matrix<double, 7, 1> g, c;
  volatile double sink = 0;

  double t_crba = median_ns([&] { pinocchio::crba(model, data, q); sink = data.M(0, 0); });
  double t_nle = median_ns([&] { pinocchio::nonLinearEffects(model, data, q, v); sink = data.nle(0); });
  double t_jac = median_ns([&] {
    pinocchio::computeJointJacobians(model, data, q);
    pinocchio::updateFramePlacement(model, data, fid);
    Jd.setZero();
    pinocchio::getFrameJacobian(model, data, fid, pinocchio::LOCAL_WORLD_ALIGNED, Jd);
    sink = Jd(0, 0);
  });
  double t_pipe = median_ns([&] {
    pinocchio::crba(model, data, q);
    data.M.triangularView<Eigen::StrictlyLower>() = data.M.transpose().triangularView<Eigen::StrictlyLower>();
    M = data.M;
    pinocchio::nonLinearEffects(model, data, q, v);
    g = pinocchio::computeGeneralizedGravity(model, data, q);
    c = data.nle - g;
    pinocchio::computeJointJacobians(model, data, q);
    pinocchio::updateFramePlacement(model, data, fid);
    Jd.setZero();
    pinocchio::getFrameJacobian(model, data, fid, pinocchio::LOCAL_WORLD_ALIGNED, Jd);
    J = Jd;
    Eigen::LLT<Eigen::Matrix<double, 7, 7>> llt(M);
    MinvJt = llt.solve(J.transpose());
    Eigen::LLT<Eigen::Matrix<double, 6, 6>> llt6(J * MinvJt);
    Lambda = llt6.solve(Eigen::Matrix<double, 6, 6>::Identity());
    Jbar = MinvJt * Lambda;
    Nt = Eigen::Matrix<double, 7, 7>::Identity() - J.transpose() * Jbar.transpose();
    sink = Nt(0, 0) + c(0);
  });
  std::printf("{\"mass_matrix\":%.1f,\"nonlinear_effects\":%.1f,\"jacobian\":%.1f,\"pipeline\":%.1f,\"unit\":\"ns\",\"model\":\"pinocchio %s, panda reduced (fingers locked)\"}\n",
              t_crba, t_nle, t_jac, t_pipe, PINOCCHIO_VERSION);
  return 0;
}
