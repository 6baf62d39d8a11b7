// FK of the tilt scope's two links (x_i, x_{i+1}) plus both geometric Jacobians: the kinematic work of
// one RCM control step. Goal: ≤ 5 µs on one core.
#include <pivot/robot/endoscope.hpp>
#include <pivot/robot/kinematics.hpp>

#include "kdl_chain.hpp"  // private to the robot layer: the KDL chain behind the model

#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainjnttojacsolver.hpp>

#include <benchmark/benchmark.h>

namespace {
using namespace pivot::robot;

void BM_FkTwoLinksTwoJacobians(benchmark::State& state) {
  const RobotModel model = loadEndoscopeRobot(defaultUrdfPath(), tiltEndoscope());
  KinematicsData data(model);
  const LinkId camera = model.linkId(tiltEndoscope().link_optical);
  const LinkId x_i = model.linkId(tiltEndoscope().link_i);
  Eigen::Matrix<double, 6, 7> J_i, J_ip1;
  Eigen::VectorXd q = authorsStartConfiguration();
  for (auto _ : state) {
    q[0] += 1e-9;
    forwardKinematics(model, data, q);
    linkJacobian(model, data, x_i, J_i);
    linkJacobian(model, data, camera, J_ip1);
    benchmark::DoNotOptimize(data.linkPose(camera));
    benchmark::DoNotOptimize(data.linkPose(x_i));
    benchmark::DoNotOptimize(J_i.data());
    benchmark::DoNotOptimize(J_ip1.data());
  }
}
BENCHMARK(BM_FkTwoLinksTwoJacobians);

// Baseline: the same quantities from KDL's stock solvers (each call re-runs FK), as a ratio reference.
void BM_KdlSolversBaseline(benchmark::State& state) {
  const RobotModel model = loadEndoscopeRobot(defaultUrdfPath(), tiltEndoscope());
  const LinkId camera = model.linkId(tiltEndoscope().link_optical);
  const LinkId x_i = model.linkId(tiltEndoscope().link_i);
  KDL::ChainFkSolverPos_recursive fk(kdlChain(model));
  KDL::ChainJntToJacSolver jac(kdlChain(model));
  KDL::JntArray q(7);
  q.data = authorsStartConfiguration();
  KDL::Frame f_i, f_ip1;
  KDL::Jacobian J_i(7), J_ip1(7);
  for (auto _ : state) {
    q(0) += 1e-9;
    fk.JntToCart(q, f_i, x_i);
    fk.JntToCart(q, f_ip1, camera);
    jac.JntToJac(q, J_i, x_i);
    jac.JntToJac(q, J_ip1, camera);
    benchmark::DoNotOptimize(f_i);
    benchmark::DoNotOptimize(f_ip1);
    benchmark::DoNotOptimize(J_i.data.data());
    benchmark::DoNotOptimize(J_ip1.data.data());
  }
}
BENCHMARK(BM_KdlSolversBaseline);
}  // namespace

BENCHMARK_MAIN();
