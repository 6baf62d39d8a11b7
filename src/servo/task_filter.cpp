#include <pivot/servo/task_filter.hpp>

#include <algorithm>

namespace pivot::servo {

TaskErrorFilter::TaskErrorFilter(int length) : buffer_(static_cast<std::size_t>(std::max(1, length)), Vector6d::Zero()) {}

const TaskErrorFilter::Vector6d& TaskErrorFilter::push(const Vector6d& sample) {
  buffer_[static_cast<std::size_t>(next_)] = sample;
  next_ = (next_ + 1) % length();
  count_ = std::min(count_ + 1, length());
  // Recomputed from the window (not a running sum) so rounding never accumulates.
  mean_.setZero();
  for (int k = 0; k < count_; ++k) mean_ += buffer_[static_cast<std::size_t>(k)];
  mean_ /= static_cast<double>(count_);
  return mean_;
}

void TaskErrorFilter::clear() {
  next_ = 0;
  count_ = 0;
  mean_.setZero();
}

}  // namespace pivot::servo
