#include <pivot/vision/direct_alignment.hpp>

#include <pivot/vision/homography.hpp>

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace pivot::vision {
namespace {

bool toGreyFloat(const cv::Mat& image, cv::Mat& grey) {
  if (image.empty() || image.depth() != CV_8U) return false;
  cv::Mat g;
  if (image.channels() == 3) {
    cv::cvtColor(image, g, cv::COLOR_BGR2GRAY);
  } else if (image.channels() == 4) {
    cv::cvtColor(image, g, cv::COLOR_BGRA2GRAY);
  } else if (image.channels() == 1) {
    g = image;
  } else {
    return false;
  }
  g.convertTo(grey, CV_32F);
  return true;
}

/// Level image: area-downscaled by 2^level, smoothed.
void makeLevel(const cv::Mat& full, int level, double sigma, cv::Mat& out) {
  if (level == 0) {
    out = full.clone();
  } else {
    const cv::Size size(std::max(8, full.cols >> level), std::max(8, full.rows >> level));
    cv::resize(full, out, size, 0, 0, cv::INTER_AREA);
  }
  if (sigma > 0.0) cv::GaussianBlur(out, out, cv::Size(0, 0), sigma);
}

inline float sampleBilinear(const cv::Mat& img, float x, float y) {
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const float fx = x - x0, fy = y - y0;
  const float* r0 = img.ptr<float>(y0);
  const float* r1 = img.ptr<float>(y0 + 1);
  return (1 - fy) * ((1 - fx) * r0[x0] + fx * r0[x0 + 1]) + fy * ((1 - fx) * r1[x0] + fx * r1[x0 + 1]);
}

/// Pixel → level pixel (pixel-centre rule): x_l = (x + 0.5)·s − 0.5.
Eigen::Matrix3d levelTransform(double s) {
  Eigen::Matrix3d S;
  S << s, 0, 0.5 * s - 0.5, 0, s, 0.5 * s - 0.5, 0, 0, 1;
  return S;
}

double median(std::vector<float>& v) {
  if (v.empty()) return 0.0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

}  // namespace

const char* toString(RefineStatus status) {
  switch (status) {
    case RefineStatus::Converged: return "converged";
    case RefineStatus::MaxIterations: return "max_iterations";
    case RefineStatus::NoTarget: return "no_target";
    case RefineStatus::InvalidImage: return "invalid_image";
    case RefineStatus::TooFewPixels: return "too_few_pixels";
    case RefineStatus::Diverged: return "diverged";
  }
  return "unknown";
}

Eigen::Matrix<double, 2, 8> warpParameterJacobian(double u, double v) {
  Eigen::Matrix<double, 2, 8> J;
  J << u, v, 1, 0, 0, 0, -u * u, -u * v,  //
      0, 0, 0, u, v, 1, -u * v, -v * v;
  return J;
}

DirectAligner::DirectAligner(const RefineParams& params) : params_(params) {}

bool DirectAligner::setTarget(const cv::Mat& target, const cv::Mat& mask) {
  levels_.clear();
  cv::Mat grey;
  if (target.cols < 16 || target.rows < 16 || !toGreyFloat(target, grey)) return false;
  if (!mask.empty() && (mask.size() != target.size() || mask.type() != CV_8UC1)) return false;
  size_ = target.size();
  const int n_levels = std::clamp(params_.levels, 1, 4);
  for (int l = n_levels - 1; l >= 0; --l) {  // coarse first
    Level level;
    cv::Mat img;
    makeLevel(grey, l, params_.smoothing_sigma_px, img);
    level.size = img.size();
    level.scale = static_cast<double>(img.cols) / grey.cols;
    cv::Mat gx, gy;
    cv::Sobel(img, gx, CV_32F, 1, 0, 3, 1.0 / 8.0);
    cv::Sobel(img, gy, CV_32F, 0, 1, 3, 1.0 / 8.0);
    cv::Mat level_mask;
    if (!mask.empty()) cv::resize(mask, level_mask, img.size(), 0, 0, cv::INTER_NEAREST);
    level.norm_cx = 0.5 * (img.cols - 1);
    level.norm_cy = 0.5 * (img.rows - 1);
    level.norm_scale = 0.5 * std::hypot(img.cols, img.rows);
    const int step = l == 0 ? std::max(1, params_.sample_step) : std::max(1, (params_.sample_step + 1) / 2);
    for (int y = 2; y < img.rows - 2; y += step) {
      for (int x = 2; x < img.cols - 2; x += step) {
        if (!level_mask.empty() && !level_mask.at<unsigned char>(y, x)) continue;
        const float tx = gx.at<float>(y, x), ty = gy.at<float>(y, x);
        if (std::hypot(tx, ty) < params_.min_gradient) continue;
        // ∂W/∂p at p = 0 for H = I + [p1 p2 p3; p4 p5 p6; p7 p8 0] in normalised coordinates;
        // the gradient is per level pixel, so × norm_scale per normalised unit.
        const float u = static_cast<float>((x - level.norm_cx) / level.norm_scale);
        const float v = static_cast<float>((y - level.norm_cy) / level.norm_scale);
        const Eigen::RowVector2d grad(tx * level.norm_scale, ty * level.norm_scale);
        const Eigen::Matrix<float, 8, 1> sd = (grad * warpParameterJacobian(u, v)).transpose().cast<float>();
        level.x.push_back(static_cast<float>(x));
        level.y.push_back(static_cast<float>(y));
        level.t.push_back(img.at<float>(y, x));
        level.sd.push_back(sd);
      }
    }
    levels_.push_back(std::move(level));
  }
  // the full level must keep pixels: a flat target cannot be aligned
  if (levels_.back().x.size() < 64) {
    levels_.clear();
    return false;
  }
  return true;
}

RefineResult DirectAligner::refine(const cv::Mat& live, const Eigen::Matrix3d& G_initial, const cv::Mat& live_mask) const {
  RefineResult result;
  result.G = G_initial;
  if (levels_.empty()) return result;
  result.status = RefineStatus::InvalidImage;
  if (!G_initial.allFinite() || live.size() != size_) return result;
  if (!live_mask.empty() && (live_mask.size() != live.size() || live_mask.type() != CV_8UC1)) return result;
  try {
    cv::Mat grey;
    if (!toGreyFloat(live, grey)) return result;
    const int n_levels = static_cast<int>(levels_.size());
    Eigen::Matrix3d G = G_initial;  // full-resolution pixels
    std::vector<float> residual, weight, value, abs_dev;
    for (int li = 0; li < n_levels; ++li) {
      const Level& L = levels_[static_cast<std::size_t>(li)];
      const int level_index = n_levels - 1 - li;
      cv::Mat img;
      makeLevel(grey, level_index, params_.smoothing_sigma_px, img);
      cv::Mat mask_l;
      if (!live_mask.empty()) cv::resize(live_mask, mask_l, img.size(), 0, 0, cv::INTER_NEAREST);
      const Eigen::Matrix3d S = levelTransform(L.scale);
      Eigen::Matrix3d N;  // normalised → level pixels
      N << L.norm_scale, 0, L.norm_cx, 0, L.norm_scale, L.norm_cy, 0, 0, 1;
      const Eigen::Matrix3d N_inv = N.inverse();
      Eigen::Matrix3d G_l = S * G * S.inverse();
      const std::size_t n = L.x.size();
      residual.resize(n);
      weight.assign(n, 1.0f);
      value.resize(n);
      std::vector<char> valid(n, 0);
      Eigen::Matrix<double, Eigen::Dynamic, 8> A(static_cast<Eigen::Index>(n), 8);  // √w · sd rows
      Eigen::VectorXd rw(static_cast<Eigen::Index>(n));                           // √w · r
      double gain = 1.0, bias = 0.0;
      const float xmax = static_cast<float>(img.cols - 2), ymax = static_cast<float>(img.rows - 2);
      for (int it = 0; it < params_.max_iterations; ++it) {
        ++result.iterations;
        // warp the live image at the target samples
        int n_valid = 0;
        double sw = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
        for (std::size_t i = 0; i < n; ++i) {
          const double X = G_l(0, 0) * L.x[i] + G_l(0, 1) * L.y[i] + G_l(0, 2);
          const double Y = G_l(1, 0) * L.x[i] + G_l(1, 1) * L.y[i] + G_l(1, 2);
          const double Z = G_l(2, 0) * L.x[i] + G_l(2, 1) * L.y[i] + G_l(2, 2);
          valid[i] = 0;
          if (!(Z > 1e-9)) continue;
          const float u = static_cast<float>(X / Z), v = static_cast<float>(Y / Z);
          if (!(u >= 1.0f && v >= 1.0f && u < xmax && v < ymax)) continue;
          if (!mask_l.empty() && !mask_l.at<unsigned char>(static_cast<int>(v + 0.5f), static_cast<int>(u + 0.5f))) continue;
          value[i] = sampleBilinear(img, u, v);
          valid[i] = 1;
          ++n_valid;
          const double w = weight[i];
          sw += w;
          sx += w * value[i];
          sy += w * L.t[i];
          sxx += w * value[i] * value[i];
          sxy += w * value[i] * L.t[i];
        }
        if (n_valid < 64 || sw <= 0.0) {
          result.status = RefineStatus::TooFewPixels;
          result.G = G_initial;
          return result;
        }
        // photometric gain and bias: weighted least squares of T on I(Gx)
        const double var = sxx - sx * sx / sw;
        gain = var > 1e-9 ? (sxy - sx * sy / sw) / var : 1.0;
        if (!(gain > 0.2 && gain < 5.0)) gain = 1.0;
        bias = (sy - gain * sx) / sw;
        abs_dev.clear();
        for (std::size_t i = 0; i < n; ++i) {
          if (!valid[i]) continue;
          residual[i] = static_cast<float>(gain * value[i] + bias - L.t[i]);
          abs_dev.push_back(std::abs(residual[i]));
        }
        const double sigma = std::max(0.5, 1.4826 * median(abs_dev));
        const double c = params_.tukey_c * sigma;
        // Gauss–Newton normal equations H = Σ w sdᵀ sd, b = Σ w r sdᵀ as one product of the weighted rows
        int inliers = 0;
        double wrr = 0.0, wsum = 0.0;
        for (std::size_t i = 0; i < n; ++i) {
          if (!valid[i]) {
            weight[i] = 0.0f;
            continue;
          }
          const double r = residual[i];
          const double q = r / c;
          const float w = std::abs(q) < 1.0 ? static_cast<float>((1 - q * q) * (1 - q * q)) : 0.0f;
          weight[i] = w;
          if (w <= 0.0f) continue;
          const double sqrt_w = std::sqrt(static_cast<double>(w));
          A.row(inliers) = sqrt_w * L.sd[i].cast<double>().transpose();
          rw(inliers) = sqrt_w * r;
          ++inliers;
          wrr += w * r * r;
          wsum += w;
        }
        const auto A_used = A.topRows(inliers);
        Eigen::Matrix<double, 8, 8> H;
        H.setZero();
        H.selfadjointView<Eigen::Lower>().rankUpdate(A_used.transpose());
        H = H.selfadjointView<Eigen::Lower>();
        const Eigen::Matrix<double, 8, 1> b = A_used.transpose() * rw.head(inliers);
        if (li == n_levels - 1) {
          result.inlier_fraction = static_cast<double>(inliers) / static_cast<double>(n_valid);
          result.rms_residual = wsum > 0 ? std::sqrt(wrr / wsum) : 0.0;
        }
        // T + SD Δp = a I(Gx) + b  →  Δp = H⁻¹ Σ w SDᵀ r   (inverse compositional)
        const Eigen::Matrix<double, 8, 1> dp = Eigen::LDLT<Eigen::Matrix<double, 8, 8>>(H).solve(b);
        if (!dp.allFinite()) break;
        Eigen::Matrix3d D;  // W(x; Δp) in normalised coordinates
        D << 1 + dp(0), dp(1), dp(2), dp(3), 1 + dp(4), dp(5), dp(6), dp(7), 1;
        const Eigen::Matrix3d D_level = N * D * N_inv;
        G_l = G_l * D_level.inverse();
        G_l /= G_l(2, 2);
        const double moved = cornerDistance(D_level, Eigen::Matrix3d::Identity(), L.size) / L.scale;
        if (moved < params_.stop_px) {
          result.status = RefineStatus::Converged;
          break;
        }
        result.status = RefineStatus::MaxIterations;
      }
      G = S.inverse() * G_l * S;
      G /= G(2, 2);
      result.gain = gain;
      result.bias = bias;
    }
    result.correction_px = cornerDistance(G, G_initial, size_);
    if (!G.allFinite() || result.correction_px > params_.max_correction_px ||
        result.inlier_fraction < params_.min_inlier_fraction) {
      result.status = RefineStatus::Diverged;
      result.G = G_initial;
      return result;
    }
    result.G = G;
  } catch (const cv::Exception&) {
    result.status = RefineStatus::InvalidImage;
    result.G = G_initial;
  } catch (const std::bad_alloc&) {
    result.status = RefineStatus::InvalidImage;
    result.G = G_initial;
  }
  return result;
}

}  // namespace pivot::vision
