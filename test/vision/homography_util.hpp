#pragma once
#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace pivot::vision::test {

/// Mean distance between the images of the four corners of a w×h image under A and B.
inline double cornerError(const Eigen::Matrix3d& A, const Eigen::Matrix3d& B, cv::Size size) {
  const double w = size.width, h = size.height;
  double sum = 0.0;
  for (const Eigen::Vector3d& c : {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(w, 0, 1), Eigen::Vector3d(w, h, 1),
                                  Eigen::Vector3d(0, h, 1)}) {
    const Eigen::Vector3d a = A * c, b = B * c;
    sum += (a.head<2>() / a.z() - b.head<2>() / b.z()).norm();
  }
  return sum / 4.0;
}

}  // namespace pivot::vision::test
