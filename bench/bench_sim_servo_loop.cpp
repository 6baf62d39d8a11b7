// The simulated closed loop of the servo (issue: servo benchmark): real-time factor of a whole servo —
// 1 kHz physics, 200 Hz control, 30 Hz endoscope frames rendered with optics, preprocessed, matched
// against the stored view, task error, filter, controller — with SIFT and with ORB; and the per-frame
// latency from image to new task error (ServoSession::processFrame). Goal: real-time factor ≥ 2.
// Second argument: simulated image latency in ms (0 = every frame processed, 100 = the scenarios' default,
// where a single vision worker skips the frames that arrive while it is busy).
#include <pivot/robot/endoscope.hpp>
#include <pivot/servo/session.hpp>
#include <pivot/sim/simulation.hpp>

#include <benchmark/benchmark.h>
#include <opencv2/core/utility.hpp>

#include <chrono>
#include <memory>
#include <stdexcept>

namespace {
using namespace pivot;
constexpr double kPeriod = 0.005;


// A scene with one stored view (7 cm inserted) and the scope turned away from it by 8°.
struct Loop {
  explicit Loop(vision::Detector detector) {
    servo::SessionParams params;
    params.homography.detector = detector;
    session = std::make_unique<servo::ServoSession>(model, robot::tiltEndoscope(), sim::toVisionCameraModel(sim.endoscopeCameraModel()), params);
    sim.step(0.01);
    if (!session->initialiseRcm(sim.robot().readJointState())) throw std::runtime_error("RCM initialisation refused");
    moveTo(sim.configurationAboutTrocar(0.07));
    servo::Frame frame;
    sim.endoscopeCamera().latestFrame(frame);
    const servo::Response r = session->capture(frame, sim.robot().readJointState());
    if (!r) throw std::runtime_error(std::string("capture refused: ") + servo::describe(r.reason));
    moveTo(sim.configurationAboutTrocar(0.07, 0.14));
  }
  // Moves the arm there within its limits (a straight joint-space ramp at 0.2 rad/s), then settles.
  void moveTo(const Eigen::VectorXd& q_goal) {
    const Eigen::VectorXd q0 = sim.robot().readJointState().position;
    const int steps = 1 + static_cast<int>((q_goal - q0).cwiseAbs().maxCoeff() / (0.2 * kPeriod));
    for (int k = 1; k <= steps; ++k) {
      sim.robot().commandJointPositions(q0 + (q_goal - q0) * (static_cast<double>(k) / steps));
      sim.step(kPeriod);
    }
    sim.step(0.1);
  }
  // As in `pivot scenario`: one vision worker needing latency_s of simulated time per frame; frames that
  // arrive meanwhile are skipped (latency 0: every 30 Hz frame is processed).
  void tick(double latency_s) {
    sim.advanceTo(sim.time() + kPeriod);
    const servo::JointState js = sim.robot().readJointState();
    if (busy && sim.time() + 1e-9 >= done_s) {
      process(pending);
      busy = false;
    }
    servo::Frame frame;
    if (!busy && sim.endoscopeCamera().latestFrame(frame) && frame.sequence != last_sequence) {
      last_sequence = frame.sequence;
      if (latency_s <= 0) {
        process(frame);
      } else {
        pending = frame;
        busy = true;
        done_s = sim.time() + latency_s;
      }
    }
    sim.robot().commandJointPositions(session->controlStep(js).q_command);
  }

  void process(const servo::Frame& frame) {
    const auto t0 = std::chrono::steady_clock::now();
    session->processFrame(frame);
    frame_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ++frames;
  }

  sim::Simulation sim;
  bool busy = false;
  double done_s = 0;
  servo::Frame pending;
  robot::RobotModel model = robot::loadEndoscopeRobot(robot::defaultUrdfPath(), robot::tiltEndoscope());
  std::unique_ptr<servo::ServoSession> session;
  std::uint64_t last_sequence = 0;
  double frame_seconds = 0;
  int frames = 0;
};

void BM_ClosedLoopServo(benchmark::State& state) {
  cv::setNumThreads(1);
  const auto detector = static_cast<vision::Detector>(state.range(0));
  const double latency_s = 1e-3 * static_cast<double>(state.range(1));
  double simulated = 0, wall = 0, frame_seconds = 0;
  int frames = 0, converged = 0;
  for (auto _ : state) {
    state.PauseTiming();
    Loop loop(detector);
    if (!loop.session->execute(0)) {
      state.SkipWithError("execute refused");
      return;
    }
    state.ResumeTiming();
    const auto t0 = std::chrono::steady_clock::now();
    const double s0 = loop.sim.time();
    while (loop.session->feedback().state == servo::SessionState::Servoing && loop.sim.time() - s0 < 20.0) loop.tick(latency_s);
    wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    simulated += loop.sim.time() - s0;
    frame_seconds += loop.frame_seconds;
    frames += loop.frames;
    converged += loop.session->feedback().state == servo::SessionState::Converged;
  }
  state.counters["real_time_factor"] = simulated / wall;
  state.counters["frame_latency_ms"] = 1e3 * frame_seconds / std::max(1, frames);
  state.counters["servo_sim_s"] = simulated / static_cast<double>(state.iterations());
  state.counters["converged"] = static_cast<double>(converged) / static_cast<double>(state.iterations());
  state.SetLabel(std::string(vision::toString(detector)) + ", image latency " + std::to_string(state.range(1)) + " ms");
}
BENCHMARK(BM_ClosedLoopServo)
    ->Args({static_cast<int>(vision::Detector::Sift), 0})
    ->Args({static_cast<int>(vision::Detector::Orb), 0})
    ->Args({static_cast<int>(vision::Detector::Sift), 100})  // `pivot scenario`'s default
    ->Args({static_cast<int>(vision::Detector::Orb), 100})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(3);

}  // namespace

BENCHMARK_MAIN();
