// `pivot circle`: the endoscope's circular field of view in images.
#include "cli_checks.hpp"
#include "command.hpp"

#include <pivot/vision/camera_model.hpp>
#include <pivot/vision/fov_circle.hpp>
#include <pivot/vision/undistort.hpp>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>

namespace pivot::apps {
namespace {

struct CircleOptions {
  std::vector<std::string> images;
  std::string camera;
  bool undistort = false;
  double alpha = 1.0;
  int max_dim = 0;
  bool json = false;
  double max_pixels = kDefaultMaxPixels;
};

int runCircle(const CircleOptions& options) {
  if (options.undistort && options.camera.empty()) throw CLI::ValidationError("--undistort", "needs --camera");
  std::optional<vision::Undistorter> undistorter;
  if (options.undistort) undistorter.emplace(vision::loadCameraInfo(options.camera), options.alpha);
  vision::CircleParams params;
  params.working_max_dim = options.max_dim;
  int exit_code = 0;
  for (const std::string& file : options.images) {
    nlohmann::json out;
    out["file"] = file;
    cv::Mat image;
    try {
      checkImageSize(file, options.max_pixels);  // before decoding
      image = cv::imread(file, cv::IMREAD_COLOR);
    } catch (const std::exception& e) {
      std::cerr << "pivot circle: error: " << e.what() << "\n";
    }
    if (image.empty()) {
      std::cerr << "pivot circle: error: cannot read image '" << file << "'\n";
      out["error"] = "cannot read image";
      if (options.json) std::cout << out.dump() << "\n";
      exit_code = 1;
      continue;
    }
    if (undistorter) {
      cv::Mat undistorted;
      if (!undistorter->undistort(image, undistorted)) {
        std::cerr << "pivot circle: error: '" << file << "' is " << image.cols << "x" << image.rows
                  << ", the camera is " << undistorter->inputSize().width << "x" << undistorter->inputSize().height
                  << "\n";
        out["error"] = "image size differs from the camera";
        if (options.json) std::cout << out.dump() << "\n";
        exit_code = 1;
        continue;
      }
      image = undistorted;
    }
    const vision::CircleDetection d = vision::detectCircle(image, params);
    if (!d.found && exit_code == 0) exit_code = 2;
    out["found"] = d.found;
    out["center_x"] = d.circle.center_x;
    out["center_y"] = d.circle.center_y;
    out["radius"] = d.circle.radius;
    out["illumination"] = d.illumination;
    out["accepted"] = d.accepted;
    out["residual_px"] = d.residual_px;
    out["confidence"] = d.confidence;
    out["arc_deg"] = d.arc_deg;
    if (options.json) {
      std::cout << out.dump() << "\n";
    } else if (d.found) {
      std::printf("%s: centre (%.2f, %.2f) px, radius %.2f px, residual %.2f px, confidence %.2f, arc %.0f deg, "
                  "illumination %.4f, %s\n",
                  file.c_str(), d.circle.center_x, d.circle.center_y, d.circle.radius, d.residual_px, d.confidence,
                  d.arc_deg, d.illumination, d.accepted ? "accepted" : "not accepted (low confidence or fill)");
    } else {
      std::printf("%s: no field-of-view circle found\n", file.c_str());
    }
  }
  return exit_code;
}

const Command circle_command{
    "circle", "Field-of-view circle of endoscope images (exit 2 if some image has none, 1 if unreadable)",
    [](CLI::App& app) -> RunFunction {
      auto options = std::make_shared<CircleOptions>();
      app.add_option("images", options->images, "image files")->required();
      app.add_option("--camera", options->camera, "camera_info YAML (for --undistort)");
      app.add_flag("--undistort", options->undistort, "undistort first; circles are then in undistorted pixels");
      app.add_option("--alpha", options->alpha, "new-camera-matrix alpha for --undistort (default 1)")
          ->check(finiteIn(0.0, 1.0));
      addMaxPixelsOption(app, options->max_pixels);
      app.add_option("--max-dim", options->max_dim,
                     "detect on a copy whose larger side is at most this (default 0: full resolution)")
          ->check(CLI::NonNegativeNumber);
      app.add_flag("--json", options->json,
                   "one JSON object per image per line: file, center_x, center_y, radius, illumination, accepted, "
                   "residual_px, confidence, arc_deg");
      return [options] { return runCircle(*options); };
    }};

}  // namespace
}  // namespace pivot::apps
