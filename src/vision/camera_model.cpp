#include <pivot/vision/camera_model.hpp>

#include <Eigen/LU>
#include <opencv2/calib3d.hpp>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <vector>

namespace pivot::vision {
namespace {

std::vector<double> readMatrix(const YAML::Node& root, const char* key, int rows, int cols, bool required,
                               bool& present) {
  const YAML::Node node = root[key];
  present = static_cast<bool>(node);
  if (!node) {
    if (required) throw CameraInfoError(std::string("camera_info: missing '") + key + "'");
    return {};
  }
  if (!node.IsMap() || !node["data"] || !node["data"].IsSequence()) {
    throw CameraInfoError(std::string("camera_info: '") + key + "' needs rows, cols and a data list");
  }
  const int r = node["rows"] ? node["rows"].as<int>() : rows;
  const int c = node["cols"] ? node["cols"].as<int>() : cols;
  std::vector<double> data = node["data"].as<std::vector<double>>();
  if (r != rows || c != cols || static_cast<int>(data.size()) != rows * cols) {
    throw CameraInfoError(std::string("camera_info: '") + key + "' must be " + std::to_string(rows) + "×" +
                          std::to_string(cols) + " with " + std::to_string(rows * cols) + " values");
  }
  for (double v : data) {
    if (!std::isfinite(v)) throw CameraInfoError(std::string("camera_info: '") + key + "' is not finite");
  }
  return data;
}

std::string formatData(const double* values, int rows, int cols) {
  std::string out = "[";
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      char buffer[40];
      std::snprintf(buffer, sizeof buffer, "%.10g", values[r * cols + c]);
      out += buffer;
      if (r * cols + c + 1 < rows * cols) out += ", ";
    }
  }
  return out + "]";
}

void writeMatrix(std::ostringstream& out, const char* key, const double* values, int rows, int cols) {
  out << key << ":\n  rows: " << rows << "\n  cols: " << cols << "\n  data: " << formatData(values, rows, cols)
      << "\n";
}

// What a real camera_info can hold (issue 14: every value is checked, with the reason): image sides up to
// 16384 px, focal lengths in (0, 1e5] px, the principal point within a few image sizes, K upper triangular
// with K22 = 1, distortion coefficients of plausible size, R a rotation.
void checkRanges(const CameraModel& c) {
  constexpr int kMaxSide = 16384;
  constexpr double kMaxFocal = 1e5;
  constexpr double kMaxDistortion = 1e4;
  auto fail = [](const std::string& what) { throw CameraInfoError("camera_info: " + what); };
  if (c.width > kMaxSide || c.height > kMaxSide) fail("image size " + std::to_string(c.width) + "x" + std::to_string(c.height) + " over 16384 px");
  const Eigen::Matrix3d& K = c.K;
  if (K(0, 0) > kMaxFocal || K(1, 1) > kMaxFocal) fail("focal lengths must lie in (0, 1e5] px");
  if (std::abs(K(0, 1)) > kMaxFocal) fail("skew K01 out of range");
  if (K(1, 0) != 0.0 || K(2, 0) != 0.0 || K(2, 1) != 0.0) fail("camera_matrix must be upper triangular with K22 = 1");
  if (std::abs(K(0, 2)) > 4.0 * c.width || std::abs(K(1, 2)) > 4.0 * c.height) {
    fail("principal point (" + std::to_string(K(0, 2)) + ", " + std::to_string(K(1, 2)) + ") is far outside the " +
         std::to_string(c.width) + "x" + std::to_string(c.height) + " image");
  }
  if ((c.D.array().abs() > kMaxDistortion).any()) fail("distortion coefficients over 1e4 in magnitude");
  if (!c.R.allFinite() || (c.R.transpose() * c.R - Eigen::Matrix3d::Identity()).norm() > 1e-3 || c.R.determinant() < 0) {
    fail("rectification_matrix is not a rotation");
  }
  if (!c.P.allFinite() || (c.P.leftCols<3>().array().abs() > 4.0 * kMaxFocal * 4).any()) fail("projection_matrix out of range");
}

}  // namespace

cv::Mat CameraModel::cvK() const {
  cv::Mat k(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) k.at<double>(r, c) = K(r, c);
  return k;
}

cv::Mat CameraModel::cvD() const {
  cv::Mat d(1, 5, CV_64F);
  for (int i = 0; i < 5; ++i) d.at<double>(0, i) = D[i];
  return d;
}

bool CameraModel::valid() const {
  return width > 0 && height > 0 && K.allFinite() && D.allFinite() && K(0, 0) > 0 && K(1, 1) > 0 &&
         K(2, 2) == 1.0;
}

CameraModel makeCameraModel(const Eigen::Matrix3d& K, const Vector5d& D, cv::Size size,
                            const std::string& camera_name) {
  CameraModel camera;
  camera.width = size.width;
  camera.height = size.height;
  camera.camera_name = camera_name;
  camera.K = K;
  camera.D = D;
  camera.R.setIdentity();
  camera.P.setZero();
  if (camera.valid()) {
    // ROS camera_calibration: P is the optimal new camera matrix with alpha = 0.
    const cv::Mat P = cv::getOptimalNewCameraMatrix(camera.cvK(), camera.cvD(), size, 0.0, size);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) camera.P(r, c) = P.at<double>(r, c);
  } else {
    camera.P.leftCols<3>() = K;
  }
  return camera;
}

CameraModel parseCameraInfo(const std::string& yaml_text) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    throw CameraInfoError(std::string("camera_info: malformed YAML: ") + e.what());
  }
  if (!root.IsMap()) throw CameraInfoError("camera_info: not a YAML mapping");
  CameraModel camera;
  try {
    if (!root["image_width"] || !root["image_height"]) {
      throw CameraInfoError("camera_info: missing image_width / image_height");
    }
    camera.width = root["image_width"].as<int>();
    camera.height = root["image_height"].as<int>();
    if (root["camera_name"]) camera.camera_name = root["camera_name"].as<std::string>();
    if (root["distortion_model"]) camera.distortion_model = root["distortion_model"].as<std::string>();
    if (camera.distortion_model != "plumb_bob") {
      throw CameraInfoError("camera_info: distortion_model '" + camera.distortion_model +
                            "' is not supported (plumb_bob only)");
    }
    bool present = false;
    const auto k = readMatrix(root, "camera_matrix", 3, 3, true, present);
    camera.K = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(k.data());
    const auto d = readMatrix(root, "distortion_coefficients", 1, 5, true, present);
    camera.D = Eigen::Map<const Vector5d>(d.data());
    const auto r = readMatrix(root, "rectification_matrix", 3, 3, false, present);
    if (present) camera.R = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(r.data());
    const auto p = readMatrix(root, "projection_matrix", 3, 4, false, present);
    if (present) {
      camera.P = Eigen::Map<const Eigen::Matrix<double, 3, 4, Eigen::RowMajor>>(p.data());
    } else {
      camera.P.setZero();
      camera.P.leftCols<3>() = camera.K;
    }
  } catch (const YAML::Exception& e) {
    throw CameraInfoError(std::string("camera_info: bad value: ") + e.what());
  }
  if (!camera.valid()) {
    throw CameraInfoError("camera_info: invalid camera (size must be positive, K finite with fx, fy > 0)");
  }
  checkRanges(camera);
  return camera;
}

CameraModel loadCameraInfo(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw CameraInfoError("cannot read camera_info '" + path + "'");
  in.seekg(0, std::ios::end);
  if (in.tellg() > std::streampos(1 << 20)) throw CameraInfoError(path + ": camera_info over 1 MiB (refused)");
  in.seekg(0, std::ios::beg);
  std::ostringstream text;
  text << in.rdbuf();
  try {
    return parseCameraInfo(text.str());
  } catch (const CameraInfoError& e) {
    throw CameraInfoError(path + ": " + e.what());
  }
}

std::string formatCameraInfo(const CameraModel& camera) {
  std::ostringstream out;
  out << "image_width: " << camera.width << "\n";
  out << "image_height: " << camera.height << "\n";
  out << "camera_name: " << camera.camera_name << "\n";
  const Eigen::Matrix<double, 3, 3, Eigen::RowMajor> K = camera.K;
  writeMatrix(out, "camera_matrix", K.data(), 3, 3);
  out << "distortion_model: " << camera.distortion_model << "\n";
  writeMatrix(out, "distortion_coefficients", camera.D.data(), 1, 5);
  const Eigen::Matrix<double, 3, 3, Eigen::RowMajor> R = camera.R;
  writeMatrix(out, "rectification_matrix", R.data(), 3, 3);
  const Eigen::Matrix<double, 3, 4, Eigen::RowMajor> P = camera.P;
  writeMatrix(out, "projection_matrix", P.data(), 3, 4);
  return out.str();
}

void saveCameraInfo(const CameraModel& camera, const std::string& path) {
  std::ofstream out(path);
  if (!out) throw CameraInfoError("cannot write camera_info '" + path + "'");
  out << formatCameraInfo(camera);
  if (!out) throw CameraInfoError("cannot write camera_info '" + path + "'");
}

}  // namespace pivot::vision
