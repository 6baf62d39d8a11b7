// `pivot homography`: G (target → current), matches, inliers and MPD of two (preprocessed) images, and with
// intrinsics the task error of eq. (dc) through the control layer.
#include "command.hpp"

#include <pivot/vision/camera_model.hpp>
#include <pivot/vision/homography.hpp>

#ifdef PIVOT_HAVE_CONTROL
#include <pivot/control/homography_task.hpp>
#endif

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>

namespace pivot::apps {
namespace {

struct HomographyOptions {
  std::string target;
  std::string current;
  std::string camera;
  std::string K_text;
  std::string detector = "sift";
  int max_features = 500;
  double threshold = 5.0;
  bool ransac = false;
  bool json = false;
};

int runHomography(const HomographyOptions& options) {
  if (!options.camera.empty() && !options.K_text.empty()) {
    throw CLI::ValidationError("--K", "give either --camera or --K, not both");
  }
  std::optional<Eigen::Matrix3d> K;
  if (!options.camera.empty()) {
    K = vision::loadCameraInfo(options.camera).K;
  } else if (!options.K_text.empty()) {
    const std::vector<double> v = parseDoubleList(options.K_text, "--K");
    if (v.size() != 4 || !(v[0] > 0) || !(v[1] > 0)) throw CLI::ValidationError("--K", "expected fx,fy,cx,cy with fx, fy > 0");
    Eigen::Matrix3d k;
    k << v[0], 0.0, v[2], 0.0, v[1], v[3], 0.0, 0.0, 1.0;
    K = k;
  }
  vision::HomographyParams params;
  params.detector = vision::detectorFromName(options.detector);
  params.max_features = options.max_features;
  params.ransac_threshold_px = options.threshold;
  params.use_magsac = !options.ransac;
  const vision::HomographyEstimator estimator(params);
  const cv::Mat target = cv::imread(options.target, cv::IMREAD_COLOR);
  if (target.empty()) throw std::runtime_error("cannot read image '" + options.target + "'");
  const cv::Mat current = cv::imread(options.current, cv::IMREAD_COLOR);
  if (current.empty()) throw std::runtime_error("cannot read image '" + options.current + "'");

  const vision::HomographyResult r = estimator.estimate(estimator.describe(target), estimator.describe(current));
  nlohmann::json out;
  out["ok"] = r.ok();
  out["status"] = vision::toString(r.status);
  out["detector"] = vision::toString(params.detector);
  out["G"] = nlohmann::json::array();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) out["G"].push_back(r.G(i, j));
  out["target_features"] = r.target_features;
  out["current_features"] = r.current_features;
  out["matches"] = r.matches;
  out["inliers"] = r.inliers;
  out["mpd_px"] = r.mpd_px;
  out["mpd_std_px"] = r.mpd_std_px;
  bool task_ok = true;
  if (K && r.ok()) {
#ifdef PIVOT_HAVE_CONTROL
    control::Vector6d e_t;
    // One --camera/--K for both images: right when both were processed with the same crop (see
    // control/homography_task.hpp for the two-intrinsics convention).
    const control::TaskStatus task = control::homographyTaskError(r.G, *K, *K, e_t);
    if (task == control::TaskStatus::Ok) {
      out["e_v"] = {e_t[0], e_t[1], e_t[2]};
      out["e_w"] = {e_t[3], e_t[4], e_t[5]};
    } else {
      out["task_status"] = control::toString(task);
      task_ok = false;
    }
#else
    std::cerr << "pivot homography: warning: built without the control layer; e_v, e_w not computed\n";
#endif
  }
  if (options.json) {
    std::cout << out.dump() << "\n";
  } else {
    std::printf("status: %s (%s)\n", vision::toString(r.status), vision::toString(params.detector));
    std::printf("features: target %d, current %d; matches %d, inliers %d\n", r.target_features,
                r.current_features, r.matches, r.inliers);
    std::printf("MPD: %.4f ± %.4f px\n", r.mpd_px, r.mpd_std_px);
    std::printf("G (target → current):\n");
    for (int i = 0; i < 3; ++i) std::printf("  [% .8f % .8f % .8f]\n", r.G(i, 0), r.G(i, 1), r.G(i, 2));
    if (out.contains("e_v")) {
      std::printf("e_v: (% .6f, % .6f, % .6f)\ne_w: (% .6f, % .6f, % .6f)\n", out["e_v"][0].get<double>(),
                  out["e_v"][1].get<double>(), out["e_v"][2].get<double>(), out["e_w"][0].get<double>(),
                  out["e_w"][1].get<double>(), out["e_w"][2].get<double>());
    }
  }
  return r.ok() && task_ok ? 0 : 2;
}

const Command homography_command{
    "homography", "Homography G (target → current) and MPD of two processed images; e_v, e_w with intrinsics",
    [](CLI::App& app) -> RunFunction {
      auto options = std::make_shared<HomographyOptions>();
      app.add_option("target", options->target, "target (stored) view")->required();
      app.add_option("current", options->current, "current view")->required();
      app.add_option("--camera", options->camera, "camera_info YAML with K′ of the images");
      app.add_option("--K", options->K_text, "K′ as fx,fy,cx,cy");
      app.add_option("--detector", options->detector, "feature detector")->check(CLI::IsMember({"sift", "orb", "akaze"}));
      app.add_option("--max-features", options->max_features, "cap per image (default 500)")->check(CLI::PositiveNumber);
      app.add_option("--threshold", options->threshold, "reprojection threshold, px (default 5)")->check(CLI::PositiveNumber);
      app.add_flag("--ransac", options->ransac, "RANSAC instead of USAC MAGSAC++");
      app.add_flag("--json", options->json,
                   "one JSON object: ok, status, G (row-major), matches, inliers, mpd_px, mpd_std_px[, e_v, e_w]");
      return [options] { return runHomography(*options); };
    }};

}  // namespace
}  // namespace pivot::apps
