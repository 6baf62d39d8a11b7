#pragma once
/// @file
/// The largest rectangle of a given aspect ratio inside the field-of-view circle (less a safety margin),
/// clipped to the image (docs/method.md §crop), and the intrinsics of the cropped and rescaled image.
/// Unlike the authors' code (docs/method.md §crop, §D14) K′ is physically consistent: the principal point is
/// offset by the crop, and the focal lengths and principal point are scaled with the image, using
/// cv::resize's pixel-centre convention  x′ = (x − x0 + 0.5)·s − 0.5.
///
/// Usage:
///   const cv::Rect crop = pivot::vision::maxRectangleInCircle(image.size(), circle);   // 4:3, 10 px margin
///   const Eigen::Matrix3d K_prime = pivot::vision::cropAndScaleIntrinsics(K, crop, {320, 240});

#include <pivot/vision/fov_circle.hpp>

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace pivot::vision {

/// @param aspect width / height of the rectangle (4/3 default)
/// @return an integer rectangle inside the image (empty when the circle leaves no room)
cv::Rect maxRectangleInCircle(cv::Size image_size, const Circle& circle, double margin_px = 10.0,
                              double aspect = 4.0 / 3.0);

/// K of the image obtained by cropping @p crop and resizing it to @p output_size.
Eigen::Matrix3d cropAndScaleIntrinsics(const Eigen::Matrix3d& K, const cv::Rect& crop, cv::Size output_size);

}  // namespace pivot::vision
