// `pivot track`: the servo's vision on a recording — every frame preprocessed and tracked against a target
// view (features, checks, tracking, direct refinement; docs/method.md §target-tracking), one JSON line each.
#include "command.hpp"

#include <pivot/vision/camera_model.hpp>
#include <pivot/vision/frame_source.hpp>
#include <pivot/vision/preprocess.hpp>
#include <pivot/vision/target_tracker.hpp>

#ifdef PIVOT_HAVE_CONTROL
#include <pivot/control/homography_task.hpp>
#endif

#include <nlohmann/json.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <iostream>
#include <memory>

namespace pivot::apps {
namespace {

struct TrackOptions {
  std::string source;
  std::string target;
  std::string camera;
  std::string detector = "sift";
  int max_features = 500;
  int redetect_every = 15;
  double fps = 30.0;
  bool processed = false;
  bool no_tracking = false;
  bool no_refine = false;
  bool json = false;
};

double threadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return 1e3 * static_cast<double>(ts.tv_sec) + 1e-6 * static_cast<double>(ts.tv_nsec);
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(std::min<double>(v.size() - 1, std::floor(q * (v.size() - 1) + 0.5)));
  return v[i];
}

int runTrack(const TrackOptions& options) {
  const vision::CameraModel camera = vision::loadCameraInfo(options.camera);
  vision::TrackerParams params;
  params.homography.detector = vision::detectorFromName(options.detector);
  params.homography.max_features = options.max_features;
  params.redetect_every = options.redetect_every;
  params.tracking_enabled = !options.no_tracking;
  params.refine_enabled = !options.no_refine;
  vision::TargetTracker tracker(params);

  vision::FrameSource source(options.source, options.fps);  // throws with the reason
  const cv::Mat target_raw = cv::imread(options.target, cv::IMREAD_COLOR);
  if (target_raw.empty()) throw std::runtime_error("cannot read target image '" + options.target + "'");

  // Raw frames go through the Preprocessor (undistort, circle, crop, 320×240); --processed frames are
  // working images already, with K′ = the camera's K.
  std::unique_ptr<vision::Preprocessor> live_pre, target_pre;
  cv::Mat target;
  Eigen::Matrix3d K_target = camera.K;
  if (options.processed) {
    if (target_raw.size() != camera.size()) {
      throw std::runtime_error("target '" + options.target + "' is " + std::to_string(target_raw.cols) + "x" +
                               std::to_string(target_raw.rows) + ", the camera is " + std::to_string(camera.width) +
                               "x" + std::to_string(camera.height));
    }
    target = target_raw;
  } else {
    if (target_raw.size() != camera.size()) {
      throw std::runtime_error("target '" + options.target + "' is " + std::to_string(target_raw.cols) + "x" +
                               std::to_string(target_raw.rows) + ", the camera is " + std::to_string(camera.width) +
                               "x" + std::to_string(camera.height) + " (a raw frame of this camera is expected)");
    }
    live_pre = std::make_unique<vision::Preprocessor>(camera);
    target_pre = std::make_unique<vision::Preprocessor>(camera);
    vision::ProcessedFrame processed;
    const vision::PreprocessStatus st = target_pre->process(target_raw, processed);
    if (st != vision::PreprocessStatus::Ok) {
      throw std::runtime_error("target '" + options.target + "' cannot be processed: " + vision::toString(st));
    }
    target = processed.image.clone();
    K_target = processed.K;
  }
  if (source.frameSize() != camera.size()) {
    throw std::runtime_error("frames of '" + options.source + "' are " + std::to_string(source.frameSize().width) +
                             "x" + std::to_string(source.frameSize().height) + ", the camera is " +
                             std::to_string(camera.width) + "x" + std::to_string(camera.height));
  }
  if (!tracker.setTarget(target)) throw std::runtime_error("target '" + options.target + "' has no usable texture");

  std::vector<double> times_ms;
  int frames = 0, ok_frames = 0;
  cv::Mat raw;
  double t = 0.0;
  vision::ProcessedFrame processed;
  while (source.next(raw, t)) {
    const double cpu0 = threadCpuMs();
    nlohmann::json line;
    line["frame"] = frames;
    line["t"] = t;
    vision::HomographyResult h;
    Eigen::Matrix3d K_live = camera.K;
    std::string status;
    bool ok = false;
    if (raw.size() != camera.size()) {
      status = "size_mismatch";
    } else if (live_pre) {
      const vision::PreprocessStatus st = live_pre->process(raw, processed);
      if (st == vision::PreprocessStatus::Ok) {
        K_live = processed.K;
        h = tracker.update(processed.image);
        status = vision::toString(h.status);
        ok = h.ok();
      } else {
        status = vision::toString(st);
      }
    } else {
      h = tracker.update(raw);
      status = vision::toString(h.status);
      ok = h.ok();
    }
    nlohmann::json e_v = nullptr, e_w = nullptr;
#ifdef PIVOT_HAVE_CONTROL
    if (ok) {
      control::Vector6d e_t;
      if (control::homographyTaskError(h.G, K_live, K_target, e_t) == control::TaskStatus::Ok) {  // eq. (h_norm): each image its K′
        e_v = {e_t[0], e_t[1], e_t[2]};
        e_w = {e_t[3], e_t[4], e_t[5]};
      } else {
        ok = false;
        status = "task_error_failed";
      }
    }
#endif
    // the servo's MPD in the target's processed pixels (docs/method.md §mpd): the two crops may differ
    const double mpd_px = ok ? vision::servoMpdPx(h, K_live, K_target, target.size()) : -1.0;
    const double ms = threadCpuMs() - cpu0;
    times_ms.push_back(ms);
    ++frames;
    ok_frames += ok;
    line["ok"] = ok;
    line["status"] = status;
    line["inliers"] = h.inliers;
    line["mpd_px"] = ok ? nlohmann::json(mpd_px) : nlohmann::json(nullptr);
    line["paper_mpd_px"] = ok ? nlohmann::json(h.mpd_px) : nlohmann::json(nullptr);
    line["e_v"] = e_v;
    line["e_w"] = e_w;
    line["tracked"] = h.tracked;
    line["refined"] = h.refined;
    line["ms"] = ms;
    if (options.json) {
      std::cout << line.dump() << "\n";
    } else {
      std::printf("frame %4d t %7.3f s  %-18s inliers %4d  MPD %7.3f px (paper %7.3f)  %s  %6.2f ms\n", frames - 1, t,
                  status.c_str(), h.inliers, mpd_px, ok ? h.mpd_px : -1.0,
                  h.tracked ? "tracked " : "detected", ms);
    }
  }
  nlohmann::json summary;
  summary["frames"] = frames;
  summary["ok"] = ok_frames;
  summary["median_ms"] = percentile(times_ms, 0.5);
  summary["p95_ms"] = percentile(times_ms, 0.95);
  summary["detections"] = tracker.detections();
  summary["tracked"] = tracker.trackedFrames();
  if (options.json) {
    std::cout << summary.dump() << "\n";
  } else {
    std::printf("%d frames, %d ok, %d detections, %d tracked; CPU per frame median %.2f ms, p95 %.2f ms\n", frames,
                ok_frames, tracker.detections(), tracker.trackedFrames(), summary["median_ms"].get<double>(),
                summary["p95_ms"].get<double>());
  }
  return frames > 0 && ok_frames > 0 ? 0 : 2;
}

const Command track_command{
    "track",
    "Track a target view through a recording (video, image folder or glob): G, MPD, task error per frame",
    [](CLI::App& app) -> RunFunction {
      auto options = std::make_shared<TrackOptions>();
      app.add_option("source", options->source, "video file, image folder or glob")->required();
      app.add_option("--target", options->target, "target view: a raw frame of the camera (or with --processed, "
                                                   "a working image)")->required();
      app.add_option("--camera", options->camera, "camera_info YAML of the frames")->required();
      app.add_option("--detector", options->detector, "feature detector")->check(CLI::IsMember({"sift", "orb", "akaze"}));
      app.add_option("--max-features", options->max_features, "cap per image (default 500)")->check(CLI::PositiveNumber);
      app.add_option("--redetect-every", options->redetect_every, "frames between feature detections (default 15)")
          ->check(CLI::PositiveNumber);
      app.add_option("--fps", options->fps, "frame rate of image sequences, Hz (default 30)")->check(CLI::PositiveNumber);
      app.add_flag("--processed", options->processed,
                   "frames and target are working images already (no undistortion, circle, crop); K′ = the camera's K");
      app.add_flag("--no-tracking", options->no_tracking, "detect features on every frame");
      app.add_flag("--no-refine", options->no_refine, "no direct refinement (servo MPD from the feature G)");
      app.add_flag("--json", options->json,
                   "one JSON line per frame: frame, t, ok, status, inliers, mpd_px, paper_mpd_px, e_v, e_w, tracked, "
                   "refined, ms (CPU); then frames, ok, median_ms, p95_ms, detections, tracked");
      return [options] {
        try {
          return runTrack(*options);
        } catch (const vision::FrameSourceError& e) {
          std::cerr << "pivot track: error: " << e.what() << "\n";
          return 1;
        }
      };
    }};

}  // namespace
}  // namespace pivot::apps
