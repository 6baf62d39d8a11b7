// One full RCM control step (FK, two Jacobians, composite Jacobian, damped least squares, PID, limits, null-space
// term, predicted-RCM FK): RcmController::step, at n = 7 (LBR Med 7, J_cp 7 × 8) and n = 6 (UR5e, J_cp 7 × 7).
// Goal (issue 10, item 5): BM_RcmStep/7 ≤ 8 µs CPU and BM_RcmStepRcmPriority/7 ≤ 8 µs.
//
// Baseline in the same process: BM_SvdReferenceStep/7 and BM_SvdReferenceStepRcmPriority/7 are the previous
// implementation's step (fixed 7 × 8 matrices, JacobiSVD with full U and V of J_cp — and of J_RCM and the projected
// task rows for RCM priority — as the authors' code did), kept here only as a reference for the ratio.
// Also the homography task error (G, K′_live, K′_target → e_t') that precedes the step.
//
//   build/bench/bench_control --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <pivot/control/damped_least_squares.hpp>
#include <pivot/control/homography_task.hpp>
#include <pivot/control/rcm_controller.hpp>

#include <benchmark/benchmark.h>

#include <Eigen/SVD>

#include <algorithm>
#include <string>

namespace {
using namespace pivot;

#ifndef PIVOT_BENCH_MODELS_DIR
#define PIVOT_BENCH_MODELS_DIR ""
#endif

/// n = 7: the LBR Med 7 from the authors' start; n = 6: the UR5e from robot::startConfiguration().
struct Setup {
  explicit Setup(int n)
      : model(robot::loadEndoscopeRobot(std::string(PIVOT_BENCH_MODELS_DIR) +
                                            (n == 6 ? "/ur5e_storz.urdf" : "/lbr_med7_r800_storz.urdf"),
                                        robot::tiltEndoscope())),
        q0(robot::startConfiguration(model, robot::tiltEndoscope())) {
    robot::KinematicsData data(model);
    robot::forwardKinematics(model, data, q0);
    const Eigen::Vector3d x_i = data.linkPose(model.linkId(robot::tiltEndoscope().link_i)).translation();
    const Eigen::Vector3d x_ip1 = data.linkPose(model.linkId(robot::tiltEndoscope().link_optical)).translation();
    trocar = control::rcmPoint(x_i, x_ip1, 0.6);
  }
  robot::RobotModel model;
  robot::JointVector q0;
  Eigen::Vector3d trocar;
};

control::RcmStepInput stepInput(const Setup& setup) {
  control::RcmStepInput in;
  in.q = setup.q0;
  in.p_trocar_world = setup.trocar;
  in.dt = 0.005;
  in.task_camera << 0.001, -0.002, 0.01, 0.02, -0.01, 0.03;
  return in;
}

void runSteps(benchmark::State& state, control::RcmControllerParams params) {
  const Setup setup(static_cast<int>(state.range(0)));
  control::RcmController controller(setup.model, robot::tiltEndoscope(), params);
  controller.initialise(setup.q0, 0.6);
  control::RcmStepInput in = stepInput(setup);
  control::RcmStepOutput out;
  long k = 0;
  for (auto _ : state) {
    in.q[0] = setup.q0[0] + 1e-6 * static_cast<double>(k++ % 1000);  // vary the input, stay near q0
    benchmark::DoNotOptimize(controller.step(in, out));
    benchmark::DoNotOptimize(out.q_command.data());
  }
  if (out.status != control::RcmStatus::Ok) state.SkipWithError(control::toString(out.status));
}

void BM_RcmStep(benchmark::State& state) {
  control::RcmControllerParams p;  // paper gains, P_b
  p.nullspace_gain = 1.0;          // the full step: null-space term on (no effect at n = 6)
  runSteps(state, p);
}
BENCHMARK(BM_RcmStep)->Arg(7)->Arg(6);

void BM_RcmStepRcmPriority(benchmark::State& state) {
  control::RcmControllerParams p;
  p.nullspace_gain = 1.0;
  p.rcm_priority = true;
  runSteps(state, p);
}
BENCHMARK(BM_RcmStepRcmPriority)->Arg(7)->Arg(6);

// ---------------------------------------------------------------- the previous implementation (reference)

using Matrix67 = Eigen::Matrix<double, 6, 7>;
using Matrix38 = Eigen::Matrix<double, 3, 8>;
using Matrix48 = Eigen::Matrix<double, 4, 8>;
using Matrix78 = Eigen::Matrix<double, 7, 8>;
using Vector8 = Eigen::Matrix<double, 8, 1>;

/// The step as pivot computed it before issue 10 (7 joints only): the same kinematics, PID and limits, J_cp^# from
/// a JacobiSVD (full U, V) of the 7 × 8 J_cp, the null-space vector v₈ from that SVD; with RCM priority two more
/// SVDs (J_RCM and the projected task rows).
struct SvdReferenceStep {
  SvdReferenceStep(const robot::RobotModel& m, bool priority)
      : model(m),
        data(m),
        link_i(m.linkId(robot::tiltEndoscope().link_i)),
        link_optical(m.linkId(robot::tiltEndoscope().link_optical)),
        rcm_priority(priority) {}

  void step(const control::RcmStepInput& in, control::Vector7d& q_command) {
    robot::forwardKinematics(model, data, in.q);
    robot::linkJacobian(model, data, link_i, J_i);
    robot::linkJacobian(model, data, link_optical, J_ip1);
    const Eigen::Vector3d x_i = data.linkPose(link_i).translation();
    const Eigen::Isometry3d& T_camera = data.linkPose(link_optical);
    const Eigen::Vector3d x_ip1 = T_camera.translation();
    const double lambda = std::clamp(control::lambdaFromTrocar(x_i, x_ip1, in.p_trocar_world), 0.0, 1.0);
    const Eigen::Vector3d e_rcm = in.p_trocar_world - control::rcmPoint(x_i, x_ip1, lambda);
    control::Vector7d e_p, u;
    e_p << control::projectionMatrix(params.projection) * in.task_camera, e_rcm;
    integral = (integral + e_p * in.dt).cwiseMax(-params.integral_limit).cwiseMin(params.integral_limit);
    u = params.Kp.cwiseProduct(e_p) + params.Ki.cwiseProduct(integral);

    Matrix38 J_rcm;
    J_rcm.leftCols<7>() = J_i.topRows<3>() + lambda * (J_ip1.topRows<3>() - J_i.topRows<3>());
    J_rcm.col(7) = x_ip1 - x_i;
    Matrix67 J_body;
    J_body.topRows<3>() = T_camera.linear().transpose() * J_ip1.topRows<3>();
    J_body.bottomRows<3>() = T_camera.linear().transpose() * J_ip1.bottomRows<3>();
    Matrix78 J_cp;
    J_cp.topLeftCorner<4, 7>() = control::projectionMatrix(params.projection) * J_body;
    J_cp.topRightCorner<4, 1>().setZero();
    J_cp.bottomRows<3>() = J_rcm;
    svd_cp.compute(J_cp, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Vector8 x;
    if (!rcm_priority) {
      control::dampedLeastSquaresSolve(svd_cp, params.damping, u, x);
    } else {
      const Eigen::Vector3d u_rcm = u.tail<3>();
      Vector8 x_rcm;
      svd_rcm.compute(J_rcm, Eigen::ComputeFullU | Eigen::ComputeFullV);
      control::dampedLeastSquaresSolve(svd_rcm, params.damping, u_rcm, x_rcm);
      const Eigen::Matrix<double, 8, 3> V_r = svd_rcm.matrixV().leftCols<3>();
      const Eigen::Matrix<double, 8, 8> N_rcm = Eigen::Matrix<double, 8, 8>::Identity() - V_r * V_r.transpose();
      const Matrix48 J_task = J_cp.topRows<4>();
      svd_task.compute(J_task * N_rcm, Eigen::ComputeFullU | Eigen::ComputeFullV);
      const control::Vector4d u_task = u.head<4>() - J_task * x_rcm;
      Vector8 x_task;
      control::dampedLeastSquaresSolve(svd_task, params.damping, u_task, x_task);
      x = x_rcm + N_rcm * x_task;
    }
    Vector8 z;
    z << 1.0 * (q_rest - in.q), 0.0;  // null-space gain 1
    const Vector8 v_null = svd_cp.matrixV().col(7);
    x += v_null * v_null.dot(z);
    double scale = 1.0;
    for (int j = 0; j < 7; ++j) scale = std::min(scale, model.velocityLimit()[j] / std::max(std::abs(x[j]), 1e-300));
    x *= scale;
    q_command = in.q + in.dt * x.head<7>();
    robot::forwardKinematics(model, data, q_command);  // the predicted RCM error
    benchmark::DoNotOptimize(data.linkPose(link_optical));
  }

  const robot::RobotModel& model;
  robot::KinematicsData data;
  robot::LinkId link_i, link_optical;
  bool rcm_priority;
  control::RcmControllerParams params;
  control::Vector7d integral = control::Vector7d::Zero();
  control::Vector7d q_rest = control::Vector7d::Zero();
  Matrix67 J_i, J_ip1;
  Eigen::JacobiSVD<Matrix78> svd_cp;
  Eigen::JacobiSVD<Matrix38> svd_rcm;
  Eigen::JacobiSVD<Matrix48> svd_task;
};

void runReference(benchmark::State& state, bool priority) {
  const Setup setup(7);
  SvdReferenceStep reference(setup.model, priority);
  reference.q_rest = setup.q0;
  control::RcmStepInput in = stepInput(setup);
  control::Vector7d q_command;
  long k = 0;
  for (auto _ : state) {
    in.q[0] = setup.q0[0] + 1e-6 * static_cast<double>(k++ % 1000);
    reference.step(in, q_command);
    benchmark::DoNotOptimize(q_command.data());
  }
}

void BM_SvdReferenceStep(benchmark::State& state) { runReference(state, false); }
BENCHMARK(BM_SvdReferenceStep)->Arg(7);
void BM_SvdReferenceStepRcmPriority(benchmark::State& state) { runReference(state, true); }
BENCHMARK(BM_SvdReferenceStepRcmPriority)->Arg(7);

void BM_HomographyTaskError(benchmark::State& state) {
  Eigen::Matrix3d K_live, K_target;
  K_live << 386.172, 0.0, 164.881, 0.0, 390.572, 135.814, 0.0, 0.0, 1.0;
  K_target << 380.0, 0.0, 160.0, 0.0, 384.0, 130.0, 0.0, 0.0, 1.0;
  Eigen::Matrix3d G;
  G << 1.01, 0.02, 3.0, -0.01, 0.99, -2.0, 1e-5, 2e-5, 1.0;
  control::Vector6d e_t;
  for (auto _ : state) {
    G(0, 2) += 1e-9;
    benchmark::DoNotOptimize(control::homographyTaskError(G, K_live, K_target, e_t));
    benchmark::DoNotOptimize(e_t.data());
  }
}
BENCHMARK(BM_HomographyTaskError);
}  // namespace

BENCHMARK_MAIN();
