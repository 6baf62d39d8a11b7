#pragma once
// Minimal line plots drawn with OpenCV, for the scenario figures (PNG).
#include <opencv2/core.hpp>

#include <string>
#include <vector>

namespace pivot::scenario {

struct Series {
  std::string label;
  std::vector<double> x, y;
  cv::Scalar colour;
};

struct PlotSpec {
  std::string title, x_label, y_label;
  std::vector<double> vertical_markers;  ///< x positions of dotted vertical lines (vertex switches)
  bool equal_axes = false;               ///< same scale on x and y (trajectories)
  cv::Size size{900, 360};
};

/// Draws the series into one panel.
cv::Mat plot(const std::vector<Series>& series, const PlotSpec& spec);

}  // namespace pivot::scenario
