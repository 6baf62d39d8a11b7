// The runtime's loop (issue: one servo runtime): 
//  BM_RuntimeControlTick   the control thread's work per tick, excluding the wait for the next period —
//                          joint state in, robot watchdog, session step (RCM PID on the filtered task error),
//                          command out, telemetry, recorder — on test doubles of the ports (no simulator).
//  BM_ClosedLoopServo      a whole simulated servo on the runtime — 1 kHz physics, 200 Hz control, 30 Hz
//                          endoscope frames rendered with optics, vision worker, controller — with SIFT and
//                          ORB: real-time factor and per-frame vision work. Second argument: simulated image
//                          latency in ms (0 = every frame processed; 100 ≈ `pivot scenario`'s 2/30 s, where
//                          the worker drops the frames that arrive while it is busy; 30 = every frame,
//                          analysed while the next one is simulated and rendered). The simulator renders on
//                          its camera's two threads (GL, then optics), the vision worker waiting for the
//                          pixels (CameraPort::completeFrame), so the control thread never waits for a render.
//                          The vision work is measured on one core (cv::setNumThreads(1)); set
//                          PIVOT_BENCH_CV_THREADS (any value) to leave OpenCV its own thread pool.
#include <pivot/robot/endoscope.hpp>
#include <pivot/runtime/runtime.hpp>
#include <pivot/sim/backend.hpp>
#include <pivot/sim/conditions.hpp>

#include "../test/runtime/fake_ports.hpp"
#include "../test/servo/synthetic_frames.hpp"

#include <benchmark/benchmark.h>
#include <opencv2/core/utility.hpp>

#include <chrono>
#include <memory>
#include <stdexcept>

namespace {
using namespace pivot;

std::string modelsDir() {
  const char* env = std::getenv("PIVOT_MODELS_DIR");
  return env ? env : PIVOT_BENCH_MODELS_DIR;
}

// ---------------------------------------------------------------------------------------------------------
// range(0): 7 = the LBR Med 7, 6 = the UR5e (models/ur5e_storz.urdf).
void BM_RuntimeControlTick(benchmark::State& state) {
  const std::string urdf = state.range(0) == 6 ? "/ur5e_storz.urdf" : "/lbr_med7_r800_storz.urdf";
  const robot::RobotModel model = robot::loadEndoscopeRobot(modelsDir() + urdf, robot::tiltEndoscope());
  auto clock = std::make_shared<test::FakeClock>();
  auto robot = std::make_shared<test::FakeRobot>(model, clock, /*still=*/true);
  const vision::CameraModel camera_model = vision::makeCameraModel(
      (Eigen::Matrix3d() << 400, 0, 240, 0, 400, 240, 0, 0, 1).finished(), vision::Vector5d::Zero(), {480, 480});
  const cv::Mat tex = test::texture(900, 11);
  auto camera = std::make_shared<test::FakeCamera>(test::endoscopeFrame(tex, 480, 0, 0), camera_model, clock);
  servo::SessionParams params;
  params.hold_after_s = params.abort_after_s = 1e9;  // keep stepping on the last task error
  runtime::RuntimeOptions options;
  options.vision = false;  // the tick alone: the vision worker's work is BM_ClosedLoopServo's
  runtime::Runtime rt(model, robot::tiltEndoscope(), runtime::Backends{robot, camera, clock, nullptr}, params, options);
  rt.start();
  rt.runFor(0.02);
  if (!rt.initialiseRcm() || !rt.capture()) {
    state.SkipWithError("set-up refused");
    return;
  }
  rt.execute(0);
  runtime::Frame frame;
  camera->setImage(test::endoscopeFrame(tex, 480, 12, 0));
  camera->latestFrame(frame);
  rt.session().processFrame(frame);  // one task error in the filter: the controller steps on it every tick
  double t = clock->now();
  for (auto _ : state) {
    t += 0.005;
    clock->sleepUntil(t);
    rt.tickNow();
  }
  const runtime::Telemetry tele = rt.telemetry();
  if (tele.session.state != servo::SessionState::Servoing || !tele.moving) state.SkipWithError("not servoing");
  state.counters["dof"] = model.nq();
  state.SetLabel("servoing, " + std::to_string(model.nq()) + " DOF");
}
BENCHMARK(BM_RuntimeControlTick)->Arg(7)->Arg(6)->Unit(benchmark::kMicrosecond);

// ---------------------------------------------------------------------------------------------------------
// A scene with one stored view (7 cm inserted) and the scope turned away from it by 8°.
struct Loop {
  /// @param realistic the default realistic conditions (true) or the ideal world
  Loop(vision::Detector detector, double latency_s, bool realistic = true, int pipeline_depth = 1,
       const char* texture_filter = "trilinear", bool cull = true) {
    servo::SessionParams params;
    params.homography.detector = detector;
    runtime::RuntimeOptions options;
    options.vision_latency_s = latency_s;
    options.vision_pipeline_depth = pipeline_depth;
    sim::BackendOptions sim_options;
    if (!realistic) sim_options.sim.conditions = sim::loadConditions("ideal");
    sim_options.sim.conditions.image.texture_filter = texture_filter;
    sim_options.sim.cull_outside_field_stop = cull;
    ports = sim::makeBackends(sim_options);
    rt = std::make_unique<runtime::Runtime>(model, robot::tiltEndoscope(), ports, params, options);
    rt->start();
    rt->runFor(0.01);
    if (!rt->initialiseRcm()) throw std::runtime_error("RCM initialisation refused");
    // Insert 7 cm and store the view, then turn away.
    drive(2, 0.02, 3.5);
    rt->runFor(0.2);
    const servo::Response r = rt->capture();
    if (!r) throw std::runtime_error(std::string("capture refused: ") + servo::describe(r.reason));
    drive(4, 0.07, 2.0);
    rt->runFor(0.2);
  }
  void drive(int axis, double speed, double seconds) {
    servo::Vector6d twist = servo::Vector6d::Zero();
    twist[axis] = speed;
    const double end = rt->clock().now() + seconds;
    while (rt->clock().now() < end) {
      rt->twist(twist);
      rt->runFor(0.05);
    }
    rt->twist(servo::Vector6d::Zero());
  }
  robot::RobotModel model = robot::loadEndoscopeRobot(robot::defaultUrdfPath(), robot::tiltEndoscope());
  runtime::Backends ports;
  std::unique_ptr<runtime::Runtime> rt;
};

void BM_ClosedLoopServo(benchmark::State& state) {
  if (!std::getenv("PIVOT_BENCH_CV_THREADS")) cv::setNumThreads(1);
  const auto detector = static_cast<vision::Detector>(state.range(0));
  const double latency_s = 1e-3 * static_cast<double>(state.range(1));
  const bool realistic = state.range(2) != 0;
  const int depth = state.range(3) > 0 ? static_cast<int>(state.range(3)) : 1;
  static const char* const kFilters[] = {"trilinear", "bilinear"};
  const char* texture_filter = kFilters[state.range(4)];
  const bool cull = state.range(5) != 0;
  double simulated = 0, wall = 0, vision_work = 0;
  std::uint64_t frames = 0, dropped = 0;
  int converged = 0;
  for (auto _ : state) {
    state.PauseTiming();
    Loop loop(detector, latency_s, realistic, depth, texture_filter, cull);
    if (!loop.rt->execute(0)) {
      state.SkipWithError("execute refused");
      return;
    }
    const std::uint64_t frames0 = loop.rt->telemetry().frames_processed;
    const std::uint64_t dropped0 = loop.rt->telemetry().frames_dropped;
    double work = 0;
    std::uint64_t seen = frames0;
    loop.rt->setTickObserver([&](const runtime::Telemetry& t) {
      if (t.frames_processed != seen) {
        seen = t.frames_processed;
        work += t.vision_work_s;
      }
    });
    state.ResumeTiming();
    const auto t0 = std::chrono::steady_clock::now();
    const double s0 = loop.rt->clock().now();
    loop.rt->runWhile([](const runtime::Telemetry& t) { return t.session.state == servo::SessionState::Servoing; }, 20.0);
    wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    simulated += loop.rt->clock().now() - s0;
    const runtime::Telemetry t = loop.rt->telemetry();
    frames += t.frames_processed - frames0;
    dropped += t.frames_dropped - dropped0;
    vision_work += work;
    converged += t.session.state == servo::SessionState::Converged;
    state.PauseTiming();
    loop.rt->setTickObserver(nullptr);
    loop.rt->shutdown();
    state.ResumeTiming();
  }
  state.counters["real_time_factor"] = simulated / wall;
  state.counters["frame_work_ms"] = 1e3 * vision_work / static_cast<double>(std::max<std::uint64_t>(1, frames));
  state.counters["frames_dropped"] = static_cast<double>(dropped) / static_cast<double>(state.iterations());
  state.counters["servo_sim_s"] = simulated / static_cast<double>(state.iterations());
  state.counters["converged"] = static_cast<double>(converged) / static_cast<double>(state.iterations());
  state.counters["frames_processed"] = static_cast<double>(frames) / static_cast<double>(state.iterations());
  state.SetLabel(std::string(vision::toString(detector)) + ", image latency " + std::to_string(state.range(1)) + " ms, " +
                 (realistic ? "realistic" : "ideal") + ", " + std::to_string(depth) + " in flight" +
                 (state.range(4) != 0 ? std::string(", ") + texture_filter + " textures" : "") +
                 (cull ? "" : ", whole render shaded"));
}
// Third argument: 1 = the realistic world (highlights, blur, AE, JPEG, the FRI arm, breathing), 0 = ideal; the
// ratio of the two real-time factors at one frame in flight (SIFT, 100 ms) is the cost of realism.
// Fourth: RuntimeOptions::vision_pipeline_depth (frames in flight; 1 = a frame arriving meanwhile is dropped).
// Fifth: the texture filter (sim::ImageConditions::texture_filter): 0 = MuJoCo's trilinear, the default,
// 1 = bilinear in the nearest mipmap level (faster on llvmpipe, but not the same world over trials): the same loop.
// Sixth: 1 = the render shades only what the frame reads (sim::Options::cull_outside_field_stop, the default;
// the frames are the same bit for bit), 0 = the whole square render.
BENCHMARK(BM_ClosedLoopServo)
    ->Args({static_cast<int>(vision::Detector::Sift), 0, 1, 1, 0, 1})
    ->Args({static_cast<int>(vision::Detector::Orb), 0, 1, 1, 0, 1})
    // Every frame processed: a result due within one camera period, so the worker analyses frame k while
    // the world simulates frame k + 1 — but frame k + 2 is asked for only after frame k's result is applied.
    ->Args({static_cast<int>(vision::Detector::Sift), 30, 1, 1, 0, 1})
    ->Args({static_cast<int>(vision::Detector::Sift), 30, 0, 1, 0, 1})
    ->Args({static_cast<int>(vision::Detector::Sift), 100, 1, 1, 0, 1})  // one frame in three, as `pivot scenario`
    ->Args({static_cast<int>(vision::Detector::Sift), 100, 1, 1, 1, 1})
    ->Args({static_cast<int>(vision::Detector::Sift), 100, 1, 1, 0, 0})
    ->Args({static_cast<int>(vision::Detector::Sift), 100, 0, 1, 0, 1})  // the same in the ideal world
    ->Args({static_cast<int>(vision::Detector::Sift), 100, 0, 1, 1, 1})
    ->Args({static_cast<int>(vision::Detector::Orb), 100, 1, 1, 0, 1})
    // Every frame processed at 0.1 s: four frames in flight, so the camera renders frames k + 1 … k + 3 while
    // the worker analyses frame k.
    ->Args({static_cast<int>(vision::Detector::Sift), 100, 1, 4, 0, 1})
    ->Args({static_cast<int>(vision::Detector::Sift), 100, 1, 4, 1, 1})
    ->Args({static_cast<int>(vision::Detector::Sift), 100, 1, 4, 0, 0})
    ->Args({static_cast<int>(vision::Detector::Sift), 100, 0, 4, 0, 1})
    ->Args({static_cast<int>(vision::Detector::Sift), 100, 0, 4, 1, 1})
    ->Args({static_cast<int>(vision::Detector::Orb), 100, 1, 4, 0, 1})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(2);

}  // namespace

BENCHMARK_MAIN();
