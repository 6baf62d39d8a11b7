// One full RCM control step for the 7-DOF arm (FK, two Jacobians, composite Jacobian, SVD + DLS, PID, limits,
// null-space term, predicted-RCM FK): RcmController::step. Goal: ≤ 20 µs on one core.
// Also the homography task error (G, K′ → e_t') that precedes it, and the RCM-priority variant (three SVDs).
#include <pivot/control/homography_task.hpp>
#include <pivot/control/rcm_controller.hpp>

#include <benchmark/benchmark.h>

namespace {
using namespace pivot;

struct Setup {
  robot::RobotModel model = robot::loadEndoscopeRobot(robot::defaultUrdfPath(), robot::tiltEndoscope());
  control::Vector7d q0 = robot::authorsStartConfiguration();
  Eigen::Vector3d trocar;
  Setup() {
    robot::KinematicsData data(model);
    robot::forwardKinematics(model, data, q0);
    const Eigen::Vector3d x_i = data.linkPose(model.linkId(robot::tiltEndoscope().link_i)).translation();
    const Eigen::Vector3d x_ip1 = data.linkPose(model.linkId(robot::tiltEndoscope().link_optical)).translation();
    trocar = control::rcmPoint(x_i, x_ip1, 0.6);
  }
};

void runSteps(benchmark::State& state, control::RcmControllerParams params) {
  const Setup setup;
  control::RcmController controller(setup.model, robot::tiltEndoscope(), params);
  controller.initialise(setup.q0, 0.6);
  control::RcmStepInput in;
  in.q = setup.q0;
  in.p_trocar_world = setup.trocar;
  in.dt = 0.005;
  in.task_camera << 0.001, -0.002, 0.01, 0.02, -0.01, 0.03;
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
  p.nullspace_gain = 1.0;          // the full step: null-space term on
  runSteps(state, p);
}
BENCHMARK(BM_RcmStep);

void BM_RcmStepRcmPriority(benchmark::State& state) {
  control::RcmControllerParams p;
  p.nullspace_gain = 1.0;
  p.rcm_priority = true;
  runSteps(state, p);
}
BENCHMARK(BM_RcmStepRcmPriority);

void BM_HomographyTaskError(benchmark::State& state) {
  Eigen::Matrix3d K;
  K << 386.172, 0.0, 164.881, 0.0, 390.572, 135.814, 0.0, 0.0, 1.0;
  Eigen::Matrix3d G;
  G << 1.01, 0.02, 3.0, -0.01, 0.99, -2.0, 1e-5, 2e-5, 1.0;
  control::Vector6d e_t;
  for (auto _ : state) {
    G(0, 2) += 1e-9;
    benchmark::DoNotOptimize(control::homographyTaskError(G, K, e_t));
    benchmark::DoNotOptimize(e_t.data());
  }
}
BENCHMARK(BM_HomographyTaskError);
}  // namespace

BENCHMARK_MAIN();
