#include "smoothing.hpp"

#include <opencv2/imgproc.hpp>

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include <initializer_list>
#include <stdexcept>

namespace pivot::sim::detail {

EdgeAwareSmoother::EdgeAwareSmoother(const cv::Mat& weight, double sigma) : sigma_(sigma) {
  if (weight.type() != CV_32F) throw std::invalid_argument("EdgeAwareSmoother: the weights must be CV_32F");
  if (!(sigma > 0.0)) throw std::invalid_argument("EdgeAwareSmoother: sigma must be positive");
  const cv::Size size = weight.size();
  cv::GaussianBlur(weight, smoothed_weight_, cv::Size(), sigma_);
  x_.create(size, CV_32F);
  y_.create(size, CV_32F);
  for (int r = 0; r < size.height; ++r)
    for (int c = 0; c < size.width; ++c) {
      x_.at<float>(r, c) = static_cast<float>(c);
      y_.at<float>(r, c) = static_cast<float>(r);
    }
  // The weights' moments up to order 2 (global coordinates), smoothed; about each pixel below.
  cv::Mat w, wx, wy, wxx, wxy, wyy;
  weight.convertTo(w, CV_64F);
  cv::multiply(w, x_, wx, 1.0, CV_64F);
  cv::multiply(w, y_, wy, 1.0, CV_64F);
  cv::multiply(wx, x_, wxx, 1.0, CV_64F);
  cv::multiply(wx, y_, wxy, 1.0, CV_64F);
  cv::multiply(wy, y_, wyy, 1.0, CV_64F);
  for (cv::Mat* m : {&w, &wx, &wy, &wxx, &wxy, &wyy}) cv::GaussianBlur(*m, *m, cv::Size(), sigma_);
  fit_ = cv::Mat(size, CV_64FC3, cv::Scalar::all(0));
  for (int r = 0; r < size.height; ++r)
    for (int c = 0; c < size.width; ++c) {
      const double m0 = w.at<double>(r, c);
      if (!(m0 > kMinWeight) || smoothed_weight_.at<float>(r, c) >= kWhole) continue;
      // z(q) ≈ a + b (x_q − x) + c (y_q − y): the normal matrix holds the moments about p = (x, y).
      const double x = c, y = r;
      const double sx = wx.at<double>(r, c), sy = wy.at<double>(r, c);
      const double mx = sx - x * m0, my = sy - y * m0;
      const double mxx = wxx.at<double>(r, c) - 2 * x * sx + x * x * m0;
      const double mxy = wxy.at<double>(r, c) - x * sy - y * sx + x * y * m0;
      const double myy = wyy.at<double>(r, c) - 2 * y * sy + y * y * m0;
      // The weights' spread about their centroid, per direction.
      Eigen::Matrix2d spread;
      spread << mxx / m0 - (mx / m0) * (mx / m0), mxy / m0 - (mx / m0) * (my / m0),
          mxy / m0 - (mx / m0) * (my / m0), myy / m0 - (my / m0) * (my / m0);
      if (Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(spread, Eigen::EigenvaluesOnly).eigenvalues()[0] < kMinSpread)
        continue;
      Eigen::Matrix3d normal;
      normal << m0, mx, my, mx, mxx, mxy, my, mxy, myy;
      // a = row · (Z₀, Z_x − x Z₀, Z_y − y Z₀), with Z the smoothed wz, wzx, wzy.
      const Eigen::RowVector3d row = normal.inverse().row(0);
      fit_.at<cv::Vec3d>(r, c) = cv::Vec3d(row[0] - row[1] * x - row[2] * y, row[1], row[2]);
    }
}

void EdgeAwareSmoother::apply(cv::Mat& weighted, float no_data) const {
  if (weighted.type() != CV_32F || weighted.size() != smoothed_weight_.size()) {
    throw std::invalid_argument("EdgeAwareSmoother::apply: a CV_32F image of the weights' size");
  }
  // The fit's three smoothings in double: its coefficients cancel (k₀ holds −k₁ x − k₂ y).
  cv::Mat z0, zx, zy;
  weighted.convertTo(z0, CV_64F);
  cv::multiply(z0, x_, zx, 1.0, CV_64F);
  cv::multiply(z0, y_, zy, 1.0, CV_64F);
  for (cv::Mat* m : {&z0, &zx, &zy}) cv::GaussianBlur(*m, *m, cv::Size(), sigma_);
  cv::GaussianBlur(weighted, weighted, cv::Size(), sigma_);
  for (int r = 0; r < weighted.rows; ++r) {
    const float* s_row = smoothed_weight_.ptr<float>(r);
    const cv::Vec3d* fit_row = fit_.ptr<cv::Vec3d>(r);
    const double* z0_row = z0.ptr<double>(r);
    const double* zx_row = zx.ptr<double>(r);
    const double* zy_row = zy.ptr<double>(r);
    float* z_row = weighted.ptr<float>(r);
    for (int c = 0; c < weighted.cols; ++c) {
      if (s_row[c] >= kWhole) continue;  // the plain smoothing
      const cv::Vec3d& k = fit_row[c];
      if (k[0] != 0.0 || k[1] != 0.0 || k[2] != 0.0) {
        z_row[c] = static_cast<float>(k[0] * z0_row[c] + k[1] * zx_row[c] + k[2] * zy_row[c]);
      } else {
        z_row[c] = s_row[c] > kMinWeight ? z_row[c] / s_row[c] : no_data;
      }
    }
  }
}

}  // namespace pivot::sim::detail
