#pragma once
/// @file
/// Moving average of the task error over the last N frames (paper §Generic Results: buffer length 10).
/// Cleared at every vertex change, on convergence, cancel and failure (the authors never cleared it).

#include <Eigen/Core>

#include <vector>

namespace pivot::servo {

class TaskErrorFilter {
 public:
  using Vector6d = Eigen::Matrix<double, 6, 1>;
  /// @param length window in frames, ≥ 1. Allocates once here.
  explicit TaskErrorFilter(int length = 10);
  /// Adds a sample and returns the mean of the last min(count, length) samples.
  const Vector6d& push(const Vector6d& sample);
  void clear();
  bool empty() const { return count_ == 0; }
  int size() const { return count_; }
  int length() const { return static_cast<int>(buffer_.size()); }
  /// The current mean (zero when empty).
  const Vector6d& mean() const { return mean_; }

 private:
  std::vector<Vector6d> buffer_;
  int next_ = 0;
  int count_ = 0;
  Vector6d mean_ = Vector6d::Zero();
};

}  // namespace pivot::servo
