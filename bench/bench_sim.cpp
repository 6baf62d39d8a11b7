// The simulator's per-frame cost and real-time factor.
//   build-sim/bench/bench_sim --benchmark_counters_tabular=true
// Goal (issue 5): render + optics ≤ 10 ms per frame. Camera 30 Hz, control 200 Hz, physics 1 kHz.
// Issue 12: the realistic conditions (highlights, motion blur, AE, JPEG, the FRI arm with its sensors and
// the wall's external torque) against the ideal world in the same run: second argument 1 vs 0.
#include <pivot/sim/simulation.hpp>

#include <benchmark/benchmark.h>

#include <cstdlib>
#include <ctime>

namespace {
/// CPU time of the whole process (all threads, llvmpipe's rasteriser threads included), seconds.
double processCpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}
}  // namespace

namespace {

/// range(0): raw frame size; range(1): 1 = realistic conditions, 0 = ideal.
pivot::sim::Options benchOptions(benchmark::State& state) {
  pivot::sim::Options o;
  o.endoscope_size_px = static_cast<int>(state.range(0));
  const bool realistic = state.range(1) != 0;
  if (!realistic) o.conditions = pivot::sim::loadConditions("ideal");
  state.SetLabel(realistic ? "realistic" : "ideal");
  return o;
}

/// Puts the scope 7 cm in with an instrument in view (a typical frame).
void typicalView(pivot::sim::Simulation& sim) {
  sim.placeArm(sim.configurationAboutTrocar(0.07, 0.05, 0.0));
  sim.setInstrumentPose(0, {0.0, 0.0, 0.15});
  sim.step(2.0);
  (void)sim.renderEndoscope();  // GL context, texture upload
}

void BM_EndoscopeRenderPlusOptics(benchmark::State& state) {
  pivot::sim::Simulation sim(benchOptions(state));
  typicalView(sim);
  const double cpu0 = processCpuSeconds();
  for (auto _ : state) {
    sim.step(0.001);  // a new noise frame each time
    benchmark::DoNotOptimize(sim.renderEndoscope().data);
  }
  state.counters["raw_px"] = static_cast<double>(state.range(0));
  // Load-independent cost: CPU of all threads per frame (wall time ≈ this / cores on an idle machine).
  state.counters["process_cpu_ms"] = 1e3 * (processCpuSeconds() - cpu0) / static_cast<double>(state.iterations());
}
BENCHMARK(BM_EndoscopeRenderPlusOptics)
    ->Args({480, 0})
    ->Args({480, 1})
    ->Args({400, 0})
    ->Args({320, 0})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

/// Where a frame's time goes (Simulation::frameTruth's stage times, wall ms per frame), at the raw render's
/// scale range(0) / 100 (Options::render_scale: the ideal render's focal length relative to the raw frame's;
/// lower renders fewer pixels and softens the image) in the realistic world (range(1) = 1) or the ideal one;
/// range(2): the texture filter (ImageConditions::texture_filter): 0 = MuJoCo's trilinear (the default),
/// 1 = bilinear in the nearest mipmap level; range(3) = 1: the render shades only what the frame reads
/// (Options::cull_outside_field_stop, the default), 0: all of it. PIVOT_BENCH_SET=section.field=value changes
/// one condition (e.g. image.specular=0), as `--set` does for `pivot scenario`.
void BM_EndoscopeFrameStages(benchmark::State& state) {
  pivot::sim::Options o;
  o.render_scale = 0.01 * static_cast<double>(state.range(0));
  const bool realistic = state.range(1) != 0;
  if (!realistic) o.conditions = pivot::sim::loadConditions("ideal");
  static const char* const kFilters[] = {"trilinear", "bilinear"};
  o.conditions.image.texture_filter = kFilters[state.range(2)];
  o.cull_outside_field_stop = state.range(3) != 0;
  if (const char* e = std::getenv("PIVOT_BENCH_SET")) pivot::sim::applyConditionOverride(o.conditions, e);
  state.SetLabel(std::string(realistic ? "realistic" : "ideal") +
                 (state.range(2) != 0 ? std::string(", ") + kFilters[state.range(2)] : std::string()) +
                 (state.range(3) != 0 ? "" : ", whole render shaded"));
  pivot::sim::Simulation sim(o);
  typicalView(sim);
  double render = 0, highlights = 0, optics = 0, finish = 0;
  const double cpu0 = processCpuSeconds();
  for (auto _ : state) {
    sim.step(0.001);
    benchmark::DoNotOptimize(sim.renderEndoscope().data);
    const pivot::sim::FrameTruth t = sim.frameTruth();
    render += t.render_s;
    highlights += t.highlights_s;
    optics += t.optics_s;
    finish += t.finish_s;
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["render_ms"] = 1e3 * render / n;
  state.counters["highlights_ms"] = 1e3 * highlights / n;
  state.counters["optics_ms"] = 1e3 * optics / n;
  state.counters["finish_ms"] = 1e3 * finish / n;
  state.counters["process_cpu_ms"] = 1e3 * (processCpuSeconds() - cpu0) / n;
}
BENCHMARK(BM_EndoscopeFrameStages)
    ->Args({100, 1, 0, 1})
    ->Args({100, 1, 0, 0})
    ->Args({100, 1, 1, 1})
    ->Args({100, 1, 1, 0})
    ->Args({75, 1, 0, 1})
    ->Args({60, 1, 0, 1})
    ->Args({20, 1, 0, 1})
    ->Args({100, 0, 0, 1})
    ->Args({100, 0, 0, 0})
    ->Args({100, 0, 1, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

void BM_EndoscopeIdealRenderOnly(benchmark::State& state) {
  pivot::sim::Simulation sim(benchOptions(state));
  typicalView(sim);
  const double cpu0 = processCpuSeconds();
  for (auto _ : state) benchmark::DoNotOptimize(sim.renderEndoscopeIdeal().data);
  state.counters["process_cpu_ms"] = 1e3 * (processCpuSeconds() - cpu0) / static_cast<double>(state.iterations());
}
BENCHMARK(BM_EndoscopeIdealRenderOnly)->Args({480, 0})->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_OverviewRender(benchmark::State& state) {
  pivot::sim::Simulation sim(benchOptions(state));
  typicalView(sim);
  (void)sim.overviewImage();
  for (auto _ : state) benchmark::DoNotOptimize(sim.overviewImage().data);
}
BENCHMARK(BM_OverviewRender)->Args({480, 0})->Unit(benchmark::kMillisecond)->UseRealTime();

/// One simulated second: 1000 physics steps, a joint command every 5 ms (200 Hz, a slow sweep of A1),
/// the newest camera frame fetched 30 times (each one rendered with optics), an instrument path.
void BM_RealTimeFactor(benchmark::State& state) {
  pivot::sim::Simulation sim(benchOptions(state));
  typicalView(sim);
  sim.setInstrumentPath(1, {{sim.time(), {0.0, 0.0, 0.05}}, {sim.time() + 1e6, {0.0, 0.0, 0.05}}});
  Eigen::VectorXd q = sim.robot().readJointState().position;
  double simulated = 0.0;
  pivot::servo::Frame frame;
  const double cpu0 = processCpuSeconds();
  for (auto _ : state) {
    const double start = sim.time();
    for (int k = 1; k <= 200; ++k) {
      q[0] += 1e-4;
      sim.robot().commandJointPositions(q);
      sim.advanceTo(start + 0.005 * k);
      if ((k * 3) % 20 < 3) sim.endoscopeCamera().latestFrame(frame);  // 30 per second
    }
    simulated += sim.time() - start;
    benchmark::DoNotOptimize(frame.image.data);
  }
  state.counters["simulated_s"] = simulated;
  state.counters["real_time_factor"] = benchmark::Counter(simulated, benchmark::Counter::kIsRate);
  state.counters["frames"] = static_cast<double>(frame.sequence);
  // Real-time factor on an otherwise idle machine with all cores: simulated time / process CPU time × cores is
  // an upper bound; simulated / CPU is the single-core figure.
  state.counters["rtf_per_cpu_core"] = simulated / (processCpuSeconds() - cpu0);
}
BENCHMARK(BM_RealTimeFactor)->Args({480, 0})->Args({480, 1})->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(3.0);

/// Physics only (no frames): the 1 kHz arm integration, phantom and instrument updates.
void BM_PhysicsOnly(benchmark::State& state) {
  pivot::sim::Simulation sim(benchOptions(state));
  for (auto _ : state) sim.step(1.0);
  state.counters["real_time_factor"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_PhysicsOnly)->Args({480, 0})->Args({480, 1})->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
