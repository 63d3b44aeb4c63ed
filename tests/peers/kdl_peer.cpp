// KDL reference for the dynamics peer tests: reads a URDF with kdl_parser, extracts the chain
// root→tip, and for every case line "q1..qn dq1..dqn" on stdin prints, on one line each:
// M (row-major), g, C(q,dq)dq, J (6×n row-major, KDL ref point = tip origin, base axes), T (4×4 row-major).
#include <kdl/chaindynparam.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainjnttojacsolver.hpp>
#include <kdl_parser/kdl_parser.hpp>
#include <cstdio>
#include <iostream>
#include <string>

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: kdl_peer URDF ROOT TIP < cases\n");
    return 2;
  }
  KDL::Tree tree;
  if (!kdl_parser::treeFromFile(argv[1], tree)) {
    std::fprintf(stderr, "kdl_peer: cannot parse %s\n", argv[1]);
    return 1;
  }
  KDL::Chain chain;
  if (!tree.getChain(argv[2], argv[3], chain)) {
    std::fprintf(stderr, "kdl_peer: no chain %s -> %s\n", argv[2], argv[3]);
    return 1;
  }
  const unsigned n = chain.getNrOfJoints();
  KDL::ChainDynParam dyn(chain, KDL::Vector(0.0, 0.0, -9.81));
  KDL::ChainJntToJacSolver jac_solver(chain);
  KDL::ChainFkSolverPos_recursive fk(chain);
  KDL::JntArray q(n), dq(n), g(n), c(n);
  KDL::JntSpaceInertiaMatrix M(n);
  KDL::Jacobian J(n);
  KDL::Frame T;
  std::printf("nq %u\n", n);
  while (true) {
    for (unsigned i = 0; i < n; ++i)
      if (!(std::cin >> q(i))) return 0;
    for (unsigned i = 0; i < n; ++i)
      if (!(std::cin >> dq(i))) return 1;
    if (dyn.JntToMass(q, M) < 0 || dyn.JntToGravity(q, g) < 0 || dyn.JntToCoriolis(q, dq, c) < 0 ||
        jac_solver.JntToJac(q, J) < 0 || fk.JntToCart(q, T) < 0) {
      std::fprintf(stderr, "kdl_peer: solver failed\n");
      return 1;
    }
    std::printf("M");
    for (unsigned r = 0; r < n; ++r)
      for (unsigned k = 0; k < n; ++k) std::printf(" %.17g", M(r, k));
    std::printf("\ng");
    for (unsigned r = 0; r < n; ++r) std::printf(" %.17g", g(r));
    std::printf("\nc");
    for (unsigned r = 0; r < n; ++r) std::printf(" %.17g", c(r));
    std::printf("\nJ");
    for (unsigned r = 0; r < 6; ++r)
      for (unsigned k = 0; k < n; ++k) std::printf(" %.17g", J(r, k));
    std::printf("\nT");
    for (unsigned r = 0; r < 3; ++r) {
      for (unsigned k = 0; k < 3; ++k) std::printf(" %.17g", T.M(r, k));
      std::printf(" %.17g", T.p(r));
    }
    std::printf(" 0 0 0 1\n");
  }
}
