// needs: vision
// A raw endoscope frame → 320×240 working image + K′, then G and MPD against a stored view.
// Usage: example_03_preprocess_and_homography CAMERA.yaml TARGET_RAW.png CURRENT_RAW.png
#include <pivot/vision/camera_model.hpp>
#include <pivot/vision/homography.hpp>
#include <pivot/vision/preprocess.hpp>

#include <opencv2/imgcodecs.hpp>

#include <cstdio>

int main(int argc, char** argv) {
  using namespace pivot::vision;
  if (argc != 4) {
    std::fprintf(stderr, "usage: %s CAMERA.yaml TARGET_RAW.png CURRENT_RAW.png\n", argv[0]);
    return 1;
  }
  const CameraModel camera = loadCameraInfo(argv[1]);  // ROS camera_info (ost.yaml)
  Preprocessor preprocessor(camera);                   // remap tables computed once here
  const HomographyEstimator estimator;                 // SIFT, ratio 0.7, MAGSAC 5 px

  ProcessedFrame frame;
  if (preprocessor.process(cv::imread(argv[2]), frame) != PreprocessStatus::Ok) return 2;
  const ViewFeatures target = estimator.describe(frame.image);  // cached per stored view

  const PreprocessStatus status = preprocessor.process(cv::imread(argv[3]), frame);
  if (status != PreprocessStatus::Ok) {
    std::fprintf(stderr, "current frame: %s\n", toString(status));
    return 2;
  }
  const HomographyResult result = estimator.estimate(target, estimator.describe(frame.image));
  std::printf("K′: fx %.2f fy %.2f cx %.2f cy %.2f\n", frame.K(0, 0), frame.K(1, 1), frame.K(0, 2), frame.K(1, 2));
  std::printf("%s: %d matches, %d inliers, MPD %.2f px\n", toString(result.status), result.matches, result.inliers,
              result.mpd_px);
  return result.ok() ? 0 : 2;
}
