// `pivot preprocess`: raw endoscope frame → undistort → circle → crop → rescale, with K′.
#include "cli_checks.hpp"
#include "command.hpp"

#include <pivot/vision/camera_model.hpp>
#include <pivot/vision/preprocess.hpp>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <cstdio>
#include <iostream>
#include <memory>

namespace pivot::apps {
namespace {

struct PreprocessOptions {
  std::string camera;
  std::string image;
  std::string out;
  std::string out_camera;
  std::string size = "320x240";
  double alpha = 1.0;
  double margin = 10.0;
  bool no_undistort = false;
  bool full_resolution_circle = false;
  bool json = false;
  double max_pixels = kDefaultMaxPixels;
};

cv::Size parseSize(const std::string& text) {
  const auto x = text.find_first_of("xX");
  try {
    if (x != std::string::npos) {
      const int w = std::stoi(text.substr(0, x)), h = std::stoi(text.substr(x + 1));
      if (w >= 8 && h >= 8 && w <= 8192 && h <= 8192) return {w, h};
    }
  } catch (const std::exception&) {
  }
  throw CLI::ValidationError("--size", "expected WIDTHxHEIGHT (8x8 to 8192x8192), got '" + text + "'");
}

int runPreprocess(const PreprocessOptions& options) {
  requireOutputFolder(options.out, "--out");
  requireOutputFolder(options.out_camera, "--out-camera");
  const ImageSize size = checkImageSize(options.image, options.max_pixels);  // before decoding
  const vision::CameraModel camera = vision::loadCameraInfo(options.camera);
  if (static_cast<std::uint64_t>(camera.width) != size.width || static_cast<std::uint64_t>(camera.height) != size.height) {
    throw std::runtime_error("the camera '" + options.camera + "' is " + std::to_string(camera.width) + "x" +
                             std::to_string(camera.height) + " but '" + options.image + "' is " + std::to_string(size.width) +
                             "x" + std::to_string(size.height));
  }
  vision::PreprocessParams params;
  params.undistort = !options.no_undistort;
  params.alpha = options.alpha;
  params.margin_px = options.margin;
  params.output_size = parseSize(options.size);
  if (options.full_resolution_circle) params.circle.working_max_dim = 0;
  vision::Preprocessor preprocessor(camera, params);

  const cv::Mat raw = cv::imread(options.image, cv::IMREAD_COLOR);
  if (raw.empty()) throw std::runtime_error("cannot read image '" + options.image + "'");
  vision::ProcessedFrame frame;
  const vision::PreprocessStatus status = preprocessor.process(raw, frame);
  const bool ok = status == vision::PreprocessStatus::Ok;
  // Both outputs or neither: temp files beside them, renamed when both are written.
  AtomicOutputs outputs;
  if (ok && !cv::imwrite(outputs.stage(options.out), frame.image)) throw std::runtime_error("cannot write '" + options.out + "'");
  if (ok && !options.out_camera.empty()) {
    vision::CameraModel processed = vision::makeCameraModel(frame.K, vision::Vector5d::Zero(), frame.image.size(),
                                                            camera.camera_name + "_processed");
    outputs.writeText(options.out_camera, vision::formatCameraInfo(processed));
  }
  outputs.commit();
  const Eigen::Matrix3d& K = frame.K;
  if (options.json) {
    nlohmann::json out;
    out["ok"] = ok;
    out["status"] = vision::toString(status);
    out["illumination"] = frame.illumination;
    if (ok) {
      out["out"] = options.out;
      out["width"] = frame.image.cols;
      out["height"] = frame.image.rows;
      out["K"] = {K(0, 0), K(0, 1), K(0, 2), K(1, 0), K(1, 1), K(1, 2), K(2, 0), K(2, 1), K(2, 2)};
      out["fx"] = K(0, 0);
      out["fy"] = K(1, 1);
      out["cx"] = K(0, 2);
      out["cy"] = K(1, 2);
      out["circle"] = {{"center_x", frame.circle.center_x}, {"center_y", frame.circle.center_y},
                       {"radius", frame.circle.radius}};
      out["crop"] = {{"x", frame.crop.x}, {"y", frame.crop.y}, {"width", frame.crop.width},
                     {"height", frame.crop.height}};
    }
    std::cout << out.dump() << "\n";
  } else if (ok) {
    std::printf("circle (undistorted px): centre (%.2f, %.2f), radius %.2f, illumination %.4f\n",
                frame.circle.center_x, frame.circle.center_y, frame.circle.radius, frame.illumination);
    std::printf("crop: x %d, y %d, %d x %d → %d x %d\n", frame.crop.x, frame.crop.y, frame.crop.width,
                frame.crop.height, frame.image.cols, frame.image.rows);
    std::printf("K′: fx %.5f  fy %.5f  cx %.5f  cy %.5f\n", K(0, 0), K(1, 1), K(0, 2), K(1, 2));
    std::printf("written: %s\n", options.out.c_str());
  }
  if (!ok) {
    std::cerr << "pivot preprocess: " << vision::toString(status) << " (illumination " << frame.illumination
              << ")\n";
    return 2;
  }
  return 0;
}

const Command preprocess_command{
    "preprocess", "Raw endoscope frame → undistort, FoV circle, crop, rescale; prints K′ (exit 2 on a bad frame)",
    [](CLI::App& app) -> RunFunction {
      auto options = std::make_shared<PreprocessOptions>();
      app.add_option("image", options->image, "raw frame")->required();
      app.add_option("--camera", options->camera, "camera_info YAML of the raw frames")->required();
      app.add_option("--out", options->out, "processed image to write (PNG)")->required();
      app.add_option("--out-camera", options->out_camera, "also write K′ as camera_info YAML (D = 0)");
      app.add_option("--size", options->size, "working size WIDTHxHEIGHT (default 320x240)");
      app.add_option("--alpha", options->alpha, "undistortion alpha (default 1)")->check(finiteIn(0.0, 1.0));
      app.add_option("--margin", options->margin, "safety margin inside the circle, px (default 10)")
          ->check(finiteIn(0.0, 10000.0));
      addMaxPixelsOption(app, options->max_pixels);
      app.add_flag("--no-undistort", options->no_undistort, "take the frame as undistorted");
      app.add_flag("--full-resolution-circle", options->full_resolution_circle,
                   "detect the circle at full resolution (the reference method; slower)");
      app.add_flag("--json", options->json, "print one JSON object (ok, status, K, fx, fy, cx, cy, circle, crop)");
      return [options] { return runPreprocess(*options); };
    }};

}  // namespace
}  // namespace pivot::apps
