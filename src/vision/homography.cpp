#include <pivot/vision/homography.hpp>

#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include <Eigen/LU>
#include <Eigen/SVD>

#include <algorithm>
#include <limits>
#include <cmath>
#include <stdexcept>

namespace pivot::vision {
namespace {

constexpr int kMinImageSide = 16;

cv::Ptr<cv::Feature2D> makeDetector(const HomographyParams& params) {
  const int cap = std::max(1, params.max_features);
  switch (params.detector) {
    case Detector::Sift: return cv::SIFT::create(cap);  // OpenCV defaults otherwise (docs/method.md §homography-estimation)
    case Detector::Orb: return cv::ORB::create(cap);
    case Detector::Akaze: return cv::AKAZE::create();  // capped after detection
  }
  return cv::SIFT::create(cap);
}

int normFor(Detector detector) { return detector == Detector::Sift ? cv::NORM_L2 : cv::NORM_HAMMING; }

double cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); }

/// G must map the target image to a convex, positively oriented quadrilateral in front of the camera,
/// with an area within a factor of max_scale² of the original.
bool plausible(const Eigen::Matrix3d& G, cv::Size size, double max_scale) {
  if (!G.allFinite()) return false;
  const double w = size.width, h = size.height;
  const Eigen::Vector3d corners[4] = {{0, 0, 1}, {w, 0, 1}, {w, h, 1}, {0, h, 1}};
  Eigen::Vector2d mapped[4];
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector3d p = G * corners[i];
    if (!(p.z() > 1e-9)) return false;
    mapped[i] = p.head<2>() / p.z();
  }
  double area = 0.0;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector2d e1 = mapped[(i + 1) % 4] - mapped[i];
    const Eigen::Vector2d e2 = mapped[(i + 2) % 4] - mapped[(i + 1) % 4];
    if (!(cross(e1, e2) > 0.0)) return false;  // convex, same orientation as the image (y down)
    area += cross(mapped[i], mapped[(i + 1) % 4]);
  }
  area *= 0.5;
  const double ratio = area / (w * h);
  const double s2 = max_scale * max_scale;
  return ratio > 1.0 / s2 && ratio < s2 && std::isfinite(ratio);
}

Eigen::Matrix3d toEigen(const cv::Mat& G) {
  Eigen::Matrix3d G_e;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) G_e(r, c) = G.at<double>(r, c);
  return G_e;
}

}  // namespace

Detector detectorFromName(const std::string& name) {
  if (name == "sift") return Detector::Sift;
  if (name == "orb") return Detector::Orb;
  if (name == "akaze") return Detector::Akaze;
  throw std::invalid_argument("unknown detector '" + name + "' (sift, orb, akaze)");
}

const char* toString(Detector detector) {
  switch (detector) {
    case Detector::Sift: return "sift";
    case Detector::Orb: return "orb";
    case Detector::Akaze: return "akaze";
  }
  return "unknown";
}

const char* toString(HomographyStatus status) {
  switch (status) {
    case HomographyStatus::Ok: return "ok";
    case HomographyStatus::InvalidImage: return "invalid_image";
    case HomographyStatus::TooFewFeatures: return "too_few_features";
    case HomographyStatus::TooFewMatches: return "too_few_matches";
    case HomographyStatus::TooFewInliers: return "too_few_inliers";
    case HomographyStatus::Degenerate: return "degenerate";
    case HomographyStatus::DetectorMismatch: return "detector_mismatch";
    case HomographyStatus::LowInlierRatio: return "low_inlier_ratio";
    case HomographyStatus::PoorCoverage: return "poor_coverage";
    case HomographyStatus::IllConditioned: return "ill_conditioned";
    case HomographyStatus::Implausible: return "implausible";
    case HomographyStatus::Inconsistent: return "inconsistent";
    case HomographyStatus::RefinementFailed: return "refinement_failed";
    case HomographyStatus::NoTarget: return "no_target";
  }
  return "unknown";
}

HomographyEstimator::HomographyEstimator(const HomographyParams& params) : params_(params) {}

ViewFeatures HomographyEstimator::describe(const cv::Mat& image, const cv::Mat& mask) const {
  ViewFeatures features;
  features.detector = params_.detector;
  if (image.empty() || image.cols < kMinImageSide || image.rows < kMinImageSide) return features;
  if (image.channels() != 1 && image.channels() != 3 && image.channels() != 4) return features;
  if (!mask.empty() && (mask.size() != image.size() || mask.type() != CV_8UC1)) return features;
  try {
    cv::Mat grey;
    if (image.channels() == 3) {
      cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
    } else if (image.channels() == 4) {
      cv::cvtColor(image, grey, cv::COLOR_BGRA2GRAY);
    } else {
      grey = image;
    }
    if (grey.depth() != CV_8U) {
      double lo = 0.0, hi = 0.0;
      cv::minMaxLoc(grey, &lo, &hi);
      if (!std::isfinite(lo) || !std::isfinite(hi)) return features;
      grey.convertTo(grey, CV_8U, hi > lo ? 255.0 / (hi - lo) : 1.0, hi > lo ? -lo * 255.0 / (hi - lo) : 0.0);
    }
    const cv::Ptr<cv::Feature2D> detector = makeDetector(params_);
    if (params_.detector == Detector::Akaze) {
      detector->detect(grey, features.keypoints, mask);
      cv::KeyPointsFilter::retainBest(features.keypoints, std::max(1, params_.max_features));
      detector->compute(grey, features.keypoints, features.descriptors);
    } else {
      detector->detectAndCompute(grey, mask, features.keypoints, features.descriptors);
    }
    if (static_cast<int>(features.keypoints.size()) > params_.max_features) {  // ties can exceed the cap
      features.keypoints.resize(static_cast<std::size_t>(std::max(0, params_.max_features)));
      features.descriptors = features.descriptors.rowRange(0, std::max(0, params_.max_features)).clone();
    }
    features.image_size = image.size();
  } catch (const cv::Exception&) {
    features = ViewFeatures{};
    features.detector = params_.detector;
  }
  return features;
}

HomographyResult HomographyEstimator::estimate(const ViewFeatures& target, const ViewFeatures& current,
                                              Correspondences* inliers) const {
  HomographyResult result;
  if (target.image_size.empty() || current.image_size.empty()) {
    result.status = HomographyStatus::InvalidImage;
    return result;
  }
  if (target.detector != current.detector) {
    result.status = HomographyStatus::DetectorMismatch;
    return result;
  }
  result.target_features = target.descriptors.rows;
  result.current_features = current.descriptors.rows;
  const int min_matches = std::max(4, params_.min_matches);  // a homography needs 4 correspondences
  if (target.descriptors.rows < 2 || current.descriptors.rows < 2 || target.descriptors.rows < min_matches ||
      current.descriptors.rows < min_matches ||
      target.descriptors.type() != current.descriptors.type() ||
      target.descriptors.cols != current.descriptors.cols ||
      static_cast<int>(target.keypoints.size()) != target.descriptors.rows ||
      static_cast<int>(current.keypoints.size()) != current.descriptors.rows) {
    result.status = HomographyStatus::TooFewFeatures;
    return result;
  }
  try {
    // k = 2 nearest neighbours, query = target, train = current, Lowe's ratio test (docs/method.md §homography-estimation).
    cv::BFMatcher matcher(normFor(target.detector), false);
    std::vector<std::vector<cv::DMatch>> knn;
    matcher.knnMatch(target.descriptors, current.descriptors, knn, 2);
    std::vector<cv::Point2f> p_target, p_current;
    p_target.reserve(knn.size());
    p_current.reserve(knn.size());
    for (const auto& pair : knn) {
      if (pair.size() < 2 || !(pair[0].distance < params_.ratio * pair[1].distance)) continue;
      p_target.push_back(target.keypoints[static_cast<std::size_t>(pair[0].queryIdx)].pt);
      p_current.push_back(current.keypoints[static_cast<std::size_t>(pair[0].trainIdx)].pt);
    }
    const int matches = static_cast<int>(p_target.size());
    if (matches < min_matches) {
      result.matches = matches;
      result.status = HomographyStatus::TooFewMatches;
      return result;
    }
    std::vector<unsigned char> mask;
    HomographyResult fitted = estimateFromPoints(p_target, p_current, target.image_size, inliers ? &mask : nullptr);
    if (inliers) {
      inliers->target.clear();
      inliers->current.clear();
      for (std::size_t i = 0; i < mask.size(); ++i) {
        if (!mask[i]) continue;
        inliers->target.push_back(p_target[i]);
        inliers->current.push_back(p_current[i]);
      }
    }
    fitted.target_features = result.target_features;
    fitted.current_features = result.current_features;
    return fitted;
  } catch (const cv::Exception&) {
    result.status = HomographyStatus::Degenerate;
    result.G.setIdentity();
  } catch (const std::bad_alloc&) {
    result.status = HomographyStatus::Degenerate;
    result.G.setIdentity();
  }
  return result;
}

void HomographyEstimator::verify(const Eigen::Matrix3d& G, const std::vector<cv::Point2f>& target_inliers,
                                 cv::Size target_size, HomographyResult& result) const {
  // docs/method.md §homography-verification: each check scales with the image (ratios and areas).
  result.inlier_ratio = result.matches > 0 ? static_cast<double>(result.inliers) / result.matches : 0.0;
  result.coverage = 0.0;
  if (target_inliers.size() >= 3) {
    std::vector<cv::Point2f> hull;
    cv::convexHull(target_inliers, hull);
    result.coverage = cv::contourArea(hull) / (static_cast<double>(target_size.width) * target_size.height);
  }
  result.condition = normalisedCondition(G, target_size);
  if (!G.allFinite()) {
    result.status = HomographyStatus::Degenerate;
  } else if (result.inliers < std::max(4, params_.min_inliers)) {
    result.status = HomographyStatus::TooFewInliers;
  } else if (result.inlier_ratio < params_.min_inlier_ratio) {
    result.status = HomographyStatus::LowInlierRatio;
  } else if (result.coverage < params_.min_coverage) {
    result.status = HomographyStatus::PoorCoverage;
  } else if (!(result.condition <= params_.max_condition)) {
    result.status = HomographyStatus::IllConditioned;
  } else if (!plausible(G, target_size, params_.max_scale_change)) {
    result.status = HomographyStatus::Implausible;
  } else {
    result.status = HomographyStatus::Ok;
  }
}

HomographyResult HomographyEstimator::estimateFromPoints(const std::vector<cv::Point2f>& p_target,
                                                         const std::vector<cv::Point2f>& p_current,
                                                         cv::Size target_size,
                                                         std::vector<unsigned char>* inlier_out) const {
  HomographyResult result;
  result.matches = static_cast<int>(p_target.size());
  if (target_size.empty() || p_target.size() != p_current.size()) {
    result.status = HomographyStatus::InvalidImage;
    return result;
  }
  if (result.matches < std::max(4, params_.min_matches)) {
    result.status = HomographyStatus::TooFewMatches;
    return result;
  }
  try {
    std::vector<unsigned char> inlier_mask;
    const int method = params_.use_magsac ? cv::USAC_MAGSAC : cv::RANSAC;
    const cv::Mat G = cv::findHomography(p_target, p_current, method, params_.ransac_threshold_px, inlier_mask,
                                         2000, 0.995);
    if (G.empty() || inlier_mask.size() != p_target.size()) {
      result.status = HomographyStatus::TooFewInliers;
      return result;
    }
    result.inliers = cv::countNonZero(inlier_mask);
    Eigen::Matrix3d G_e = toEigen(G);
    if (!G_e.allFinite() || std::abs(G_e(2, 2)) < 1e-12) {
      result.status = HomographyStatus::Degenerate;
      return result;
    }
    G_e /= G_e(2, 2);
    std::vector<cv::Point2f> target_inliers;
    target_inliers.reserve(static_cast<std::size_t>(result.inliers));
    double sum = 0.0, sum_sq = 0.0;
    for (std::size_t i = 0; i < p_target.size(); ++i) {
      if (!inlier_mask[i]) continue;
      target_inliers.push_back(p_target[i]);
      // MPD: raw displacement of the inlier pairs and its (population) std (docs/method.md §mpd)
      const double d = cv::norm(p_target[i] - p_current[i]);
      sum += d;
      sum_sq += d * d;
    }
    verify(G_e, target_inliers, target_size, result);
    if (inlier_out) *inlier_out = std::move(inlier_mask);
    if (!result.ok()) return result;
    const double n = result.inliers;
    result.mpd_px = sum / n;
    result.mpd_std_px = std::sqrt(std::max(0.0, sum_sq / n - result.mpd_px * result.mpd_px));
    result.servo_mpd_px = gridDisplacement(G_e, target_size);
    result.G = G_e;
  } catch (const cv::Exception&) {
    result.status = HomographyStatus::Degenerate;
    result.G.setIdentity();
  } catch (const std::bad_alloc&) {
    result.status = HomographyStatus::Degenerate;
    result.G.setIdentity();
  }
  return result;
}

double gridDisplacement(const Eigen::Matrix3d& G, cv::Size size) {
  if (!G.allFinite()) return 1e30;
  constexpr int nx = 16, ny = 12;
  double sum = 0.0;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const Eigen::Vector3d x((i + 0.5) * size.width / nx - 0.5, (j + 0.5) * size.height / ny - 0.5, 1.0);
      const Eigen::Vector3d y = G * x;
      if (!(std::abs(y.z()) > 1e-12)) return 1e30;
      sum += (y.head<2>() / y.z() - x.head<2>()).norm();
    }
  return sum / (nx * ny);
}

Eigen::Matrix3d inTargetPixels(const Eigen::Matrix3d& G, const Eigen::Matrix3d& K_live, const Eigen::Matrix3d& K_target) {
  if (!K_live.allFinite() || !K_target.allFinite() || !G.allFinite()) return G;
  const double det = K_live.determinant();
  if (!(std::abs(det) > 1e-12)) return G;
  Eigen::Matrix3d out = K_target * K_live.inverse() * G;
  if (!(std::abs(out(2, 2)) > 1e-12) || !out.allFinite()) return G;
  return out / out(2, 2);
}

double servoMpdPx(const HomographyResult& h, const Eigen::Matrix3d& K_live, const Eigen::Matrix3d& K_target, cv::Size size) {
  if (!h.ok()) return -1.0;
  return gridDisplacement(inTargetPixels(h.G, K_live, K_target), size);
}

double cornerDistance(const Eigen::Matrix3d& A, const Eigen::Matrix3d& B, cv::Size size) {
  const double w = size.width, h = size.height;
  double sum = 0.0;
  for (const Eigen::Vector3d& c : {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(w, 0, 1), Eigen::Vector3d(w, h, 1),
                                  Eigen::Vector3d(0, h, 1)}) {
    const Eigen::Vector3d a = A * c, b = B * c;
    sum += (a.head<2>() / a.z() - b.head<2>() / b.z()).norm();
  }
  return sum / 4.0;
}

double normalisedCondition(const Eigen::Matrix3d& G, cv::Size size) {
  if (!G.allFinite()) return std::numeric_limits<double>::infinity();
  const double s = 0.5 * std::hypot(size.width, size.height);
  Eigen::Matrix3d T;  // normalised → pixels
  T << s, 0, 0.5 * size.width, 0, s, 0.5 * size.height, 0, 0, 1;
  Eigen::Matrix3d N = T.inverse() * G * T;
  if (std::abs(N(2, 2)) < 1e-12) return std::numeric_limits<double>::infinity();
  N /= N(2, 2);
  const Eigen::Vector3d sv = Eigen::JacobiSVD<Eigen::Matrix3d>(N).singularValues();
  return sv(2) > 0.0 ? sv(0) / sv(2) : std::numeric_limits<double>::infinity();
}

}  // namespace pivot::vision
