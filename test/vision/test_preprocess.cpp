#include <pivot/vision/crop.hpp>
#include <pivot/vision/preprocess.hpp>
#include <pivot/vision/undistort.hpp>

#include "synthetic.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "test_data.hpp"

namespace pv = pivot::vision;

namespace {

/// The tilt scope of docs/method.md §cameras (1000×1000).
pv::CameraModel tiltScope() { return pv::loadCameraInfo(pivot::test::modelsDirectory() + "/storz_tilt_endoscope_camera.yaml"); }

/// Sub-pixel centroid of the bright pixels (above half the maximum) of a grey image.
cv::Point2d brightCentroid(const cv::Mat& grey) {
  double max_value = 0.0;
  cv::minMaxLoc(grey, nullptr, &max_value);
  cv::Mat weights;
  cv::threshold(grey, weights, 0.5 * max_value, 0, cv::THRESH_TOZERO);
  const cv::Moments m = cv::moments(weights, false);
  return {m.m10 / m.m00, m.m01 / m.m00};
}

}  // namespace

TEST(Crop, LargestFourThreeRectangleInsideTheCircle) {
  const pv::Circle circle{499.3, 539.6, 270.0};
  const cv::Rect r = pv::maxRectangleInCircle({1000, 1000}, circle);
  // docs/method.md §crop: w = 1.6 r′, h = 1.2 r′ with r′ = r − 10
  EXPECT_NEAR(r.width, 1.6 * 260.0, 1.0);
  EXPECT_NEAR(r.height, 1.2 * 260.0, 1.0);
  for (const cv::Point2d corner : {cv::Point2d(r.x, r.y), cv::Point2d(r.x + r.width, r.y),
                                   cv::Point2d(r.x, r.y + r.height), cv::Point2d(r.x + r.width, r.y + r.height)}) {
    EXPECT_LE(std::hypot(corner.x - circle.center_x - 0.5, corner.y - circle.center_y - 0.5), 260.0 + 1.0);
  }
  // A circle larger than the image: clipped to the image, aspect ratio kept.
  const cv::Rect clipped = pv::maxRectangleInCircle({1000, 600}, pv::Circle{500.0, 300.0, 700.0});
  EXPECT_TRUE((clipped & cv::Rect(0, 0, 1000, 600)) == clipped);
  EXPECT_NEAR(clipped.height, 600, 1);
  EXPECT_NEAR(static_cast<double>(clipped.width) / clipped.height, 4.0 / 3.0, 0.01);
  EXPECT_TRUE(pv::maxRectangleInCircle({1000, 1000}, pv::Circle{500.0, 500.0, 9.0}).empty());
  EXPECT_TRUE(pv::maxRectangleInCircle({1000, 1000}, pv::Circle{-5.0, 500.0, 300.0}).empty());
}

TEST(Crop, IntrinsicsFollowTheImageThroughCropAndResize) {
  // A bright spot at a known ray; crop and cv::resize the image; the spot must land where K′ projects it.
  Eigen::Matrix3d K;
  K << 502.0, 0.0, 499.3, 0.0, 507.7, 539.6, 0.0, 0.0, 1.0;
  const Eigen::Vector3d ray(0.13, -0.07, 1.0);
  const Eigen::Vector3d p = K * ray;
  cv::Mat image = cv::Mat::zeros(1000, 1000, CV_8U);
  cv::circle(image, cv::Point(static_cast<int>(p.x() * 256), static_cast<int>(p.y() * 256)), 6 * 256,
             cv::Scalar(255), cv::FILLED, cv::LINE_AA, 8);
  cv::GaussianBlur(image, image, cv::Size(0, 0), 3.0);
  const cv::Rect crop(363, 285, 416, 312);
  const cv::Size out_size(320, 240);
  cv::Mat out;
  cv::resize(image(crop), out, out_size, 0, 0, cv::INTER_AREA);
  const Eigen::Matrix3d K_prime = pv::cropAndScaleIntrinsics(K, crop, out_size);
  const Eigen::Vector3d q = K_prime * ray;
  const cv::Point2d seen = brightCentroid(out);
  EXPECT_NEAR(seen.x, q.x(), 0.1);
  EXPECT_NEAR(seen.y, q.y(), 0.1);
  EXPECT_NEAR(K_prime(0, 0), 502.0 * 320.0 / 416.0, 1e-9);  // focal lengths scale too (docs/method.md §D14)
  EXPECT_NEAR(K_prime(1, 1), 507.7 * 240.0 / 312.0, 1e-9);
}

TEST(Preprocessor, DistortedFrameToWorkingImageWithConsistentK) {
  const pv::CameraModel camera = tiltScope();
  const pv::Undistorter undistorter(camera, 1.0);
  const Eigen::Matrix3d K_ideal = undistorter.newCameraMatrix();
  // An ideal (undistorted) frame: textured field of view of radius 270 px at the alpha = 1 image, with a
  // dark marker, rendered through the tilt scope's lens.
  const pv::Circle circle{K_ideal(0, 2), K_ideal(1, 2) + 20.0, 270.0};
  cv::Mat ideal = pv::test::texturedDisc({1000, 1000}, circle);
  const Eigen::Vector3d ray(0.05, 0.04, 1.0);
  const Eigen::Vector3d marker = K_ideal * ray;
  cv::Mat raw;
  ASSERT_TRUE(pv::Distorter(camera, K_ideal, ideal.size()).distort(ideal, raw));

  pv::Preprocessor pre(camera);
  pv::ProcessedFrame frame;
  ASSERT_EQ(pre.process(raw, frame), pv::PreprocessStatus::Ok);
  EXPECT_EQ(frame.image.size(), cv::Size(320, 240));
  EXPECT_EQ(frame.image.type(), CV_8UC3);
  EXPECT_EQ(frame.circle_status, pv::CircleStatus::Accepted);
  EXPECT_NEAR(frame.circle.center_x, circle.center_x, 2.0);
  EXPECT_NEAR(frame.circle.center_y, circle.center_y, 2.0);
  EXPECT_NEAR(frame.circle.radius, circle.radius, 2.0);
  EXPECT_TRUE(frame.K_undistorted.isApprox(K_ideal, 1e-12));
  EXPECT_NEAR(static_cast<double>(frame.crop.width) / frame.crop.height, 4.0 / 3.0, 0.01);

  // The marker's ray through K′ lands on the marker in the working image (the marker is a bright
  // spot on a dark patch drawn into the ideal frame, then distorted and undistorted again).
  cv::Mat with_marker = ideal.clone();
  cv::circle(with_marker, cv::Point(static_cast<int>(marker.x() * 16), static_cast<int>(marker.y() * 16)), 40 * 16,
             cv::Scalar::all(100), cv::FILLED, cv::LINE_AA, 4);
  cv::circle(with_marker, cv::Point(static_cast<int>(marker.x() * 16), static_cast<int>(marker.y() * 16)), 8 * 16,
             cv::Scalar::all(255), cv::FILLED, cv::LINE_AA, 4);
  ASSERT_TRUE(pv::Distorter(camera, K_ideal, ideal.size()).distort(with_marker, raw));
  ASSERT_EQ(pre.process(raw, frame), pv::PreprocessStatus::Ok);
  cv::Mat grey;
  cv::cvtColor(frame.image, grey, cv::COLOR_BGR2GRAY);
  const Eigen::Vector3d expected = frame.K * ray;
  const int half = 12;
  const cv::Rect window(static_cast<int>(expected.x()) - half, static_cast<int>(expected.y()) - half, 2 * half + 1,
                        2 * half + 1);
  ASSERT_TRUE((window & cv::Rect(0, 0, 320, 240)) == window);
  const cv::Point2d seen = brightCentroid(grey(window)) + cv::Point2d(window.x, window.y);
  EXPECT_NEAR(seen.x, expected.x(), 0.5);
  EXPECT_NEAR(seen.y, expected.y(), 0.5);
}

TEST(Preprocessor, BadFramesGiveStatusesNotExceptions) {
  const pv::CameraModel camera = tiltScope();
  pv::Preprocessor pre(camera);
  pv::ProcessedFrame frame;
  EXPECT_EQ(pre.process(cv::Mat(), frame), pv::PreprocessStatus::InvalidImage);
  EXPECT_EQ(pre.process(cv::Mat(10, 10, CV_8UC3, cv::Scalar::all(90)), frame), pv::PreprocessStatus::SizeMismatch);
  EXPECT_EQ(pre.process(cv::Mat(1000, 1000, CV_32FC3, cv::Scalar::all(0.3)), frame), pv::PreprocessStatus::InvalidImage);
  EXPECT_EQ(pre.process(cv::Mat(1000, 1000, CV_8UC3, cv::Scalar::all(0)), frame), pv::PreprocessStatus::NoCircle);
  EXPECT_EQ(pre.process(cv::Mat(1000, 1000, CV_8UC3, cv::Scalar::all(128)), frame), pv::PreprocessStatus::NoCircle);
  EXPECT_TRUE(frame.image.empty());
  pv::PreprocessParams bad;
  bad.output_size = {4, 4};
  EXPECT_THROW(pv::Preprocessor(camera, bad), std::invalid_argument);
  EXPECT_THROW(pv::Preprocessor(pv::CameraModel{}), std::invalid_argument);
}

TEST(Preprocessor, WithoutUndistortionUsesTheRawK) {
  Eigen::Matrix3d K;
  K << 600.0, 0.0, 400.0, 0.0, 600.0, 300.0, 0.0, 0.0, 1.0;
  const pv::CameraModel camera = pv::makeCameraModel(K, pv::Vector5d::Zero(), {800, 600});
  pv::PreprocessParams params;
  params.undistort = false;
  params.output_size = {160, 120};
  pv::Preprocessor pre(camera, params);
  pv::ProcessedFrame frame;
  const cv::Mat raw = pv::test::texturedDisc({800, 600}, pv::Circle{410.0, 290.0, 250.0});
  ASSERT_EQ(pre.process(raw, frame), pv::PreprocessStatus::Ok);
  EXPECT_EQ(frame.image.size(), cv::Size(160, 120));
  EXPECT_TRUE(frame.K.isApprox(pv::cropAndScaleIntrinsics(K, frame.crop, {160, 120}), 1e-12));
  EXPECT_NEAR(frame.circle.radius, 250.0, 1.5);
}
