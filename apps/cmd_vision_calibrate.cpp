// `pivot calibrate`: chessboard calibration of an endoscope camera → ROS camera_info YAML.
#include "cli_checks.hpp"
#include "command.hpp"

#include <pivot/vision/calibration.hpp>

#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>

namespace pivot::apps {
namespace {

struct CalibrateOptions {
  std::string images;
  std::string pattern = "9x6";
  double square_m = 0.0;
  std::string out;
  std::string camera_name = "camera";
  bool free_k3 = false;
  int detection_max_dim = 640;
  bool json = false;
  double max_pixels = kDefaultMaxPixels;
};

cv::Size parsePattern(const std::string& text) {
  const auto x = text.find_first_of("xX");
  try {
    if (x != std::string::npos) {
      std::size_t used_w = 0, used_h = 0;
      const int w = std::stoi(text.substr(0, x), &used_w);
      const int h = std::stoi(text.substr(x + 1), &used_h);
      if (used_w == x && used_h == text.size() - x - 1 && w >= 2 && h >= 2) return {w, h};
    }
  } catch (const std::exception&) {
  }
  throw CLI::ValidationError("--pattern", "expected COLSxROWS inner corners, e.g. 9x6, got '" + text + "'");
}

int runCalibrate(const CalibrateOptions& options) {
  vision::CalibrationParams params;
  params.pattern = parsePattern(options.pattern);
  params.square_m = options.square_m;
  params.fix_k3 = !options.free_k3;
  params.detection_max_dim = options.detection_max_dim;
  params.camera_name = options.camera_name;
  requireOutputFolder(options.out, "--out");
  const std::vector<std::string> files = vision::listImages(options.images);
  // One image size for the whole set, read from the headers before anything is decoded: a first image
  // of another size made every valid board "no pattern".
  std::optional<ImageSize> first;
  for (const std::string& file : files) {
    const ImageSize size = checkImageSize(file, options.max_pixels);
    if (!first) first = size;
    if (size.width != first->width || size.height != first->height) {
      throw std::runtime_error("images of mixed sizes: '" + file + "' is " + std::to_string(size.width) + "x" +
                               std::to_string(size.height) + ", '" + files.front() + "' is " + std::to_string(first->width) +
                               "x" + std::to_string(first->height) + " (calibrate one camera at one size)");
    }
  }
  std::fprintf(stderr, "pivot calibrate: %zu images, pattern %dx%d inner corners, square %.4f m\n", files.size(),
               params.pattern.width, params.pattern.height, params.square_m);
  const vision::CalibrationResult result = vision::calibrateChessboard(
      files, params, [](std::size_t i, std::size_t n, const std::string& file, bool found) {
        std::fprintf(stderr, "[%zu/%zu] %s: %s\n", i + 1, n, std::filesystem::path(file).filename().c_str(),
                     found ? "pattern found" : "no pattern");
      });
  AtomicOutputs outputs;
  outputs.writeText(options.out, vision::formatCameraInfo(result.camera));
  outputs.commit();
  const vision::CameraModel& c = result.camera;
  if (options.json) {
    nlohmann::json out;
    out["out"] = options.out;
    out["rms_px"] = result.rms_px;
    out["views_used"] = result.used.size();
    out["views_total"] = files.size();
    out["rejected"] = result.rejected;
    out["width"] = c.width;
    out["height"] = c.height;
    out["fx"] = c.fx();
    out["fy"] = c.fy();
    out["cx"] = c.cx();
    out["cy"] = c.cy();
    out["D"] = std::vector<double>(c.D.data(), c.D.data() + 5);
    std::cout << out.dump() << "\n";
    return 0;
  }
  std::printf("RMS reprojection error: %.4f px\n", result.rms_px);
  std::printf("views used: %zu of %zu\n", result.used.size(), files.size());
  for (const auto& file : result.rejected) std::printf("  rejected: %s\n", file.c_str());
  std::printf("image size: %d x %d\n", c.width, c.height);
  std::printf("fx %.5f  fy %.5f  cx %.5f  cy %.5f\n", c.fx(), c.fy(), c.cx(), c.cy());
  std::printf("D (k1 k2 p1 p2 k3): %.6f %.6f %.6f %.6f %.6f\n", c.D[0], c.D[1], c.D[2], c.D[3], c.D[4]);
  std::printf("written: %s\n", options.out.c_str());
  return 0;
}

const Command calibrate_command{
    "calibrate", "Chessboard calibration of the endoscope camera; writes ROS camera_info YAML (ost.yaml format)",
    [](CLI::App& app) -> RunFunction {
      auto options = std::make_shared<CalibrateOptions>();
      app.add_option("--images", options->images, "folder of images, or a glob such as 'calib/left-*.png'")->required();
      app.add_option("--pattern", options->pattern, "inner corners COLSxROWS (default 9x6)");
      app.add_option("--square", options->square_m, "edge of one chessboard square in metres")
          ->required()
          ->check(finiteIn(1e-5, 1.0));
      app.add_option("--out", options->out, "camera_info YAML to write")->required();
      app.add_option("--camera-name", options->camera_name, "camera_name in the YAML");
      app.add_flag("--free-k3", options->free_k3, "estimate k3 too (unstable on endoscope images)");
      app.add_option("--detect-size", options->detection_max_dim,
                     "corners are searched on a copy of about SIZE x 3/4·SIZE pixels (default 640)")
          ->check(CLI::Range(0, 16384));
      addMaxPixelsOption(app, options->max_pixels);
      app.add_flag("--json", options->json, "print one JSON object (rms_px, views_used, rejected, fx, fy, cx, cy, D)");
      return [options] { return runCalibrate(*options); };
    }};

}  // namespace
}  // namespace pivot::apps
