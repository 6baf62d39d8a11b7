#include <pivot/servo/task_filter.hpp>

#include <gtest/gtest.h>

namespace pivot::servo {
namespace {

TEST(TaskErrorFilter, MovingAverageOverWindowAndClear) {
  TaskErrorFilter filter(3);
  using V = TaskErrorFilter::Vector6d;
  EXPECT_TRUE(filter.empty());
  EXPECT_DOUBLE_EQ(filter.push(V::Constant(3.0))[0], 3.0);
  EXPECT_DOUBLE_EQ(filter.push(V::Constant(6.0))[0], 4.5);
  EXPECT_DOUBLE_EQ(filter.push(V::Constant(9.0))[0], 6.0);
  EXPECT_DOUBLE_EQ(filter.push(V::Constant(12.0))[0], 9.0);  // 3 dropped
  EXPECT_EQ(filter.size(), 3);
  filter.clear();
  EXPECT_TRUE(filter.empty());
  EXPECT_TRUE(filter.mean().isZero());
  EXPECT_DOUBLE_EQ(filter.push(V::Constant(1.0))[5], 1.0);  // no memory of the old samples
}

}  // namespace
}  // namespace pivot::servo
