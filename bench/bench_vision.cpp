// Per-frame vision pipeline on 1000×1000 tilt-scope frames made from the shared real images (docs/method.md
// §cameras, §target-tracking): undistort, circle, crop, rescale, features, match against a cached target, robust
// homography, MPD, tracking, direct refinement — whole and per stage, SIFT and ORB, on one core.
// BM_RealSequenceVsBaseline: the servo's pipeline against the paper's per-frame pipeline in the same process.
#include <pivot/vision/crop.hpp>
#include <pivot/vision/fov_circle.hpp>
#include <pivot/vision/homography.hpp>
#include <pivot/vision/preprocess.hpp>
#include <pivot/vision/undistort.hpp>
#include <pivot/vision/direct_alignment.hpp>
#include <pivot/vision/target_tracker.hpp>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <iostream>
#include <memory>

namespace pv = pivot::vision;

namespace {

pv::CameraModel tiltScope() { return pv::loadCameraInfo(std::string(PIVOT_BENCH_MODELS_DIR) + "/storz_tilt_endoscope_camera.yaml"); }

struct Fixture {
  pv::CameraModel camera = tiltScope();
  cv::Mat raw_target, raw_current;
  bool ok = false;

  Fixture() {
    cv::setNumThreads(1);
    const char* env = std::getenv("PIVOT_BENCH_DATA");
    const std::filesystem::path data = env && *env ? env : PIVOT_BENCH_DATA_DEFAULT;
    const cv::Mat view = cv::imread((data / "laparoscopy/laparoscopic_view.png").string(), cv::IMREAD_COLOR);
    if (view.empty()) {
      std::cerr << "bench_vision: laparoscopic_view.png not found under " << data << " (set PIVOT_BENCH_DATA)\n";
      return;
    }
    const pv::Undistorter undistorter(camera, 1.0);
    const Eigen::Matrix3d K_ideal = undistorter.newCameraMatrix();
    const pv::Distorter lens(camera, K_ideal, camera.size());
    // The current view: the target scene seen after a small camera motion (a known homography).
    cv::Mat moved;
    const cv::Mat G = (cv::Mat_<double>(3, 3) << 0.99, -0.03, 12.0, 0.025, 1.0, -7.0, 1.5e-5, -1e-5, 1.0);
    cv::warpPerspective(view, moved, G, view.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
    raw_target = render(view, K_ideal, lens);
    raw_current = render(moved, K_ideal, lens);
    ok = !raw_target.empty() && !raw_current.empty();
  }

  /// The central square of @p view inside a dark circle of radius 270 px at the principal point of the
  /// alpha = 1 undistorted image, then through the tilt scope's lens.
  cv::Mat render(const cv::Mat& view, const Eigen::Matrix3d& K_ideal, const pv::Distorter& lens) const {
    const int side = std::min(view.cols, view.rows);
    cv::Mat square;
    cv::resize(view(cv::Rect((view.cols - side) / 2, (view.rows - side) / 2, side, side)), square, {560, 560});
    cv::Mat ideal = cv::Mat::zeros(camera.size(), CV_8UC3);
    const int x0 = static_cast<int>(K_ideal(0, 2)) - 280, y0 = static_cast<int>(K_ideal(1, 2)) - 280;
    cv::Mat placed = cv::Mat::zeros(camera.size(), CV_8UC3);
    square.copyTo(placed(cv::Rect(x0, y0, 560, 560)));
    placed.copyTo(ideal, pv::circleMask(camera.size(), pv::Circle{K_ideal(0, 2), K_ideal(1, 2), 270.0}));
    cv::Mat raw;
    lens.distort(ideal, raw);
    return raw;
  }
};

Fixture& fixture() {
  static Fixture f;
  return f;
}

pv::HomographyParams paramsFor(pv::Detector detector) {
  pv::HomographyParams params;
  params.detector = detector;
  return params;
}

void BM_FullPipeline(benchmark::State& state) {
  Fixture& f = fixture();
  if (!f.ok) return state.SkipWithError("laparoscopic_view.png not found");
  const auto detector = static_cast<pv::Detector>(state.range(0));
  pv::Preprocessor pre(f.camera);
  const pv::HomographyEstimator estimator(paramsFor(detector));
  pv::ProcessedFrame frame;
  if (pre.process(f.raw_target, frame) != pv::PreprocessStatus::Ok) return state.SkipWithError("target preprocess");
  const pv::ViewFeatures target = estimator.describe(frame.image);  // cached once per stored view
  int inliers = 0;
  double mpd = 0.0;
  for (auto _ : state) {
    if (pre.process(f.raw_current, frame) != pv::PreprocessStatus::Ok) return state.SkipWithError("preprocess");
    const pv::HomographyResult r = estimator.estimate(target, estimator.describe(frame.image));
    benchmark::DoNotOptimize(r.G);
    inliers = r.inliers;
    mpd = r.mpd_px;
  }
  state.counters["fps"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["inliers"] = inliers;
  state.counters["mpd_px"] = mpd;
  state.SetLabel(pv::toString(detector));
}
BENCHMARK(BM_FullPipeline)->Arg(static_cast<int>(pv::Detector::Sift))->Arg(static_cast<int>(pv::Detector::Orb))
    ->Unit(benchmark::kMillisecond);

void BM_Preprocess(benchmark::State& state) {
  Fixture& f = fixture();
  if (!f.ok) return state.SkipWithError("laparoscopic_view.png not found");
  pv::Preprocessor pre(f.camera);
  pv::ProcessedFrame frame;
  for (auto _ : state) benchmark::DoNotOptimize(pre.process(f.raw_current, frame));
  state.SetLabel("undistort reduced copy + circle + undistort crop + rescale");
}
BENCHMARK(BM_Preprocess)->Unit(benchmark::kMillisecond);

void BM_Stage_UndistortFullFrame(benchmark::State& state) {  // for comparison: what the authors remapped
  Fixture& f = fixture();
  if (!f.ok) return state.SkipWithError("laparoscopic_view.png not found");
  const pv::Undistorter undistorter(f.camera, 1.0);
  cv::Mat out;
  for (auto _ : state) benchmark::DoNotOptimize(undistorter.undistort(f.raw_current, out));
}
BENCHMARK(BM_Stage_UndistortFullFrame)->Unit(benchmark::kMillisecond);

void BM_Stage_UndistortReducedCopy(benchmark::State& state) {
  Fixture& f = fixture();
  if (!f.ok) return state.SkipWithError("laparoscopic_view.png not found");
  const pv::Undistorter reduced(f.camera, 1.0, 0.36);
  cv::Mat out;
  for (auto _ : state) benchmark::DoNotOptimize(reduced.undistort(f.raw_current, out));
}
BENCHMARK(BM_Stage_UndistortReducedCopy)->Unit(benchmark::kMillisecond);

void BM_Stage_Circle(benchmark::State& state) {
  Fixture& f = fixture();
  if (!f.ok) return state.SkipWithError("laparoscopic_view.png not found");
  const pv::Undistorter reduced(f.camera, 1.0, 0.36);
  cv::Mat small;
  reduced.undistort(f.raw_current, small);
  pv::CircleParams params = pv::perFrameCircleParams();
  params.bilateral_diameter = 5;
  params.sigma_space = 75.0 * 0.36;
  params.working_max_dim = 0;
  for (auto _ : state) benchmark::DoNotOptimize(pv::detectCircle(small, params));
  state.SetLabel("360 px copy");
}
BENCHMARK(BM_Stage_Circle)->Unit(benchmark::kMillisecond);

void BM_Stage_CircleFullResolution(benchmark::State& state) {  // the reference method, for comparison
  Fixture& f = fixture();
  if (!f.ok) return state.SkipWithError("laparoscopic_view.png not found");
  const pv::Undistorter undistorter(f.camera, 1.0);
  cv::Mat full;
  undistorter.undistort(f.raw_current, full);
  for (auto _ : state) benchmark::DoNotOptimize(pv::detectCircle(full));
}
BENCHMARK(BM_Stage_CircleFullResolution)->Unit(benchmark::kMillisecond);

void BM_Stage_CropUndistortAndRescale(benchmark::State& state) {
  Fixture& f = fixture();
  if (!f.ok) return state.SkipWithError("laparoscopic_view.png not found");
  const pv::Undistorter undistorter(f.camera, 1.0);
  const Eigen::Matrix3d& K = undistorter.newCameraMatrix();
  const cv::Rect crop = pv::maxRectangleInCircle(f.camera.size(), pv::Circle{K(0, 2), K(1, 2), 270.0});
  cv::Mat region, out;
  for (auto _ : state) {
    undistorter.undistortRegion(f.raw_current, crop, region);
    cv::resize(region, out, {320, 240}, 0, 0, cv::INTER_AREA);
    benchmark::DoNotOptimize(pv::cropAndScaleIntrinsics(K, crop, {320, 240}));
  }
  state.SetLabel(std::to_string(crop.width) + "x" + std::to_string(crop.height) + " → 320x240");
}
BENCHMARK(BM_Stage_CropUndistortAndRescale)->Unit(benchmark::kMillisecond);

struct Processed {
  cv::Mat target, current;
};
const Processed& processed() {
  static Processed p = [] {
    Processed out;
    Fixture& f = fixture();
    if (!f.ok) return out;
    pv::Preprocessor pre(f.camera);
    pv::ProcessedFrame frame;
    if (pre.process(f.raw_target, frame) == pv::PreprocessStatus::Ok) out.target = frame.image.clone();
    if (pre.process(f.raw_current, frame) == pv::PreprocessStatus::Ok) out.current = frame.image.clone();
    return out;
  }();
  return p;
}

void BM_Stage_Features(benchmark::State& state) {
  const Processed& p = processed();
  if (p.current.empty()) return state.SkipWithError("no processed frame");
  const auto detector = static_cast<pv::Detector>(state.range(0));
  const pv::HomographyEstimator estimator(paramsFor(detector));
  std::size_t n = 0;
  for (auto _ : state) n = estimator.describe(p.current).keypoints.size();
  state.counters["features"] = static_cast<double>(n);
  state.SetLabel(pv::toString(detector));
}
BENCHMARK(BM_Stage_Features)->Arg(static_cast<int>(pv::Detector::Sift))->Arg(static_cast<int>(pv::Detector::Orb))
    ->Arg(static_cast<int>(pv::Detector::Akaze))->Unit(benchmark::kMillisecond);

void BM_Stage_MatchHomographyMpd(benchmark::State& state) {
  const Processed& p = processed();
  if (p.current.empty()) return state.SkipWithError("no processed frame");
  const auto detector = static_cast<pv::Detector>(state.range(0));
  const pv::HomographyEstimator estimator(paramsFor(detector));
  const pv::ViewFeatures target = estimator.describe(p.target), current = estimator.describe(p.current);
  pv::HomographyResult r;
  for (auto _ : state) r = estimator.estimate(target, current);
  state.counters["matches"] = r.matches;
  state.counters["inliers"] = r.inliers;
  state.SetLabel(std::string(pv::toString(detector)) + " " + pv::toString(r.status));
}
BENCHMARK(BM_Stage_MatchHomographyMpd)->Arg(static_cast<int>(pv::Detector::Sift))
    ->Arg(static_cast<int>(pv::Detector::Orb))->Arg(static_cast<int>(pv::Detector::Akaze))
    ->Unit(benchmark::kMillisecond);

void BM_Stage_DirectRefinement(benchmark::State& state) {
  const Processed& p = processed();
  if (p.current.empty()) return state.SkipWithError("no processed frame");
  const pv::HomographyEstimator estimator;
  const pv::HomographyResult h = estimator.estimate(estimator.describe(p.target), estimator.describe(p.current));
  if (!h.ok()) return state.SkipWithError("no feature estimate");
  pv::DirectAligner aligner;
  aligner.setTarget(p.target);
  pv::RefineResult r;
  for (auto _ : state) r = aligner.refine(p.current, h.G);
  state.counters["iterations"] = r.iterations;
  state.counters["correction_px"] = r.correction_px;
  state.SetLabel(pv::toString(r.status));
}
BENCHMARK(BM_Stage_DirectRefinement)->Unit(benchmark::kMillisecond);

/// The shared laparoscopy sequence (20 real frames) placed in 1000×1000 tilt-scope raw frames, played
/// forwards and backwards: a moving scope's live stream; the target is the first frame.
struct Sequence {
  std::vector<cv::Mat> raw;
  bool ok = false;
  Sequence() {
    Fixture& f = fixture();
    if (!f.ok) return;
    const char* env = std::getenv("PIVOT_BENCH_DATA");
    const std::filesystem::path data = env && *env ? env : PIVOT_BENCH_DATA_DEFAULT;
    const pv::Undistorter undistorter(f.camera, 1.0);
    const pv::Distorter lens(f.camera, undistorter.newCameraMatrix(), f.camera.size());
    std::vector<cv::Mat> frames;
    for (int i = 0; i < 20; ++i) {
      char name[64];
      std::snprintf(name, sizeof name, "laparoscopy/sequence_240x320/frame_%02d.png", i);
      const cv::Mat frame = cv::imread((data / name).string(), cv::IMREAD_COLOR);
      if (frame.empty()) return;
      frames.push_back(f.render(frame, undistorter.newCameraMatrix(), lens));
    }
    for (int i = 0; i < 20; ++i) raw.push_back(frames[static_cast<std::size_t>(i)]);
    for (int i = 18; i > 0; --i) raw.push_back(frames[static_cast<std::size_t>(i)]);
    ok = true;
  }
};
const Sequence& sequence() {
  static Sequence s;
  return s;
}

/// Whole per-frame pipeline on real 1000×1000 frames: preprocess + TargetTracker (features every frame,
/// or tracking with a detection every 15 frames), with or without direct refinement.
void BM_RealSequence(benchmark::State& state) {
  const Sequence& s = sequence();
  if (!s.ok) return state.SkipWithError("sequence not found");
  const auto detector = static_cast<pv::Detector>(state.range(0));
  const bool tracking = state.range(1) != 0, refine = state.range(2) != 0;
  Fixture& f = fixture();
  pv::Preprocessor pre(f.camera);
  pv::ProcessedFrame frame;
  if (pre.process(s.raw.front(), frame) != pv::PreprocessStatus::Ok) return state.SkipWithError("target preprocess");
  pv::TrackerParams params;
  params.homography.detector = detector;
  params.homography.max_features = static_cast<int>(state.range(3));
  params.tracking_enabled = tracking;
  params.refine_enabled = refine;
  params.seed_points = static_cast<int>(state.range(4));
  pv::TargetTracker tracker(params);
  tracker.setTarget(frame.image.clone());
  std::size_t i = 0;
  int ok = 0, n = 0;
  for (auto _ : state) {
    const cv::Mat& raw = s.raw[i++ % s.raw.size()];
    if (pre.process(raw, frame) != pv::PreprocessStatus::Ok) return state.SkipWithError("preprocess");
    const pv::HomographyResult h = tracker.update(frame.image);
    ok += h.ok();
    ++n;
  }
  state.counters["ok_fraction"] = n ? static_cast<double>(ok) / n : 0.0;
  state.counters["detections"] = tracker.detections();
  state.counters["tracked"] = tracker.trackedFrames();
  state.SetLabel(std::string(pv::toString(detector)) + (tracking ? " tracking" : " detect-every-frame") +
                 (refine ? " +refine" : "") + " cap " + std::to_string(state.range(3)) +
                 (tracking ? " seeds " + std::to_string(state.range(4)) : ""));
}
constexpr int kSift = static_cast<int>(pv::Detector::Sift), kOrb = static_cast<int>(pv::Detector::Orb);
// {detector, tracking, refine, feature cap, re-seeded points (0: track the last detection's inliers)}
BENCHMARK(BM_RealSequence)
    ->Args({kSift, 0, 0, 500, 0})
    ->Args({kSift, 0, 1, 500, 0})
    ->Args({kSift, 1, 1, 500, 0})
    ->Args({kSift, 1, 1, 250, 300})
    ->Args({kSift, 1, 1, 500, 300})
    ->Args({kSift, 1, 1, 1000, 300})
    ->Args({kOrb, 0, 0, 500, 0})
    ->Args({kOrb, 1, 1, 500, 300})
    ->Unit(benchmark::kMillisecond);

double threadCpuMs() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return 1e3 * static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_nsec);
}

/// The same real frames through the paper's per-frame pipeline (SIFT features matched to the target on
/// every frame, no refinement: the baseline) and through the servo's (TargetTracker: tracking, scheduled
/// detection, direct refinement), alternating frame by frame in one process; CPU time of this thread per
/// frame and stage: preprocess, tracker frames that only tracked, frames that detected, and the ratio.
void BM_RealSequenceVsBaseline(benchmark::State& state) {
  const Sequence& s = sequence();
  if (!s.ok) return state.SkipWithError("sequence not found");
  Fixture& f = fixture();
  pv::Preprocessor pre(f.camera);
  pv::ProcessedFrame frame;
  if (pre.process(s.raw.front(), frame) != pv::PreprocessStatus::Ok) return state.SkipWithError("target preprocess");
  const cv::Mat target = frame.image.clone();
  pv::TrackerParams baseline_params;
  baseline_params.tracking_enabled = false;
  baseline_params.refine_enabled = false;
  pv::TargetTracker baseline(baseline_params), tracker;
  baseline.setTarget(target);
  tracker.setTarget(target);
  std::size_t i = 0;
  double pre_ms = 0, baseline_ms = 0, tracked_ms = 0, detected_ms = 0;
  int n = 0, tracked_n = 0, detected_n = 0, ok = 0, baseline_ok = 0;
  for (auto _ : state) {
    const cv::Mat& raw = s.raw[i++ % s.raw.size()];
    const double t0 = threadCpuMs();
    if (pre.process(raw, frame) != pv::PreprocessStatus::Ok) return state.SkipWithError("preprocess");
    const double t1 = threadCpuMs();
    baseline_ok += baseline.update(frame.image).ok();
    const double t2 = threadCpuMs();
    const int detections = tracker.detections();
    ok += tracker.update(frame.image).ok();
    const double t3 = threadCpuMs();
    pre_ms += t1 - t0;
    baseline_ms += t2 - t1;
    if (tracker.detections() != detections) {
      detected_ms += t3 - t2;
      ++detected_n;
    } else {
      tracked_ms += t3 - t2;
      ++tracked_n;
    }
    ++n;
  }
  if (n == 0) return;
  const double tracker_ms = (tracked_ms + detected_ms) / n;
  state.counters["preprocess_ms"] = pre_ms / n;
  state.counters["baseline_ms"] = baseline_ms / n + pre_ms / n;
  state.counters["servo_ms"] = tracker_ms + pre_ms / n;
  state.counters["tracked_frame_ms"] = tracked_n ? tracked_ms / tracked_n : 0.0;
  state.counters["detect_frame_ms"] = detected_n ? detected_ms / detected_n : 0.0;
  state.counters["detect_fraction"] = static_cast<double>(detected_n) / n;
  state.counters["speedup"] = (baseline_ms / n + pre_ms / n) / (tracker_ms + pre_ms / n);
  state.counters["ok"] = static_cast<double>(ok) / n;
  state.counters["baseline_ok"] = static_cast<double>(baseline_ok) / n;
  state.SetLabel("per 1000x1000 frame, CPU ms (whole = preprocess + tracker)");
}
BENCHMARK(BM_RealSequenceVsBaseline)->Unit(benchmark::kMillisecond)->Iterations(228);

}  // namespace

BENCHMARK_MAIN();
