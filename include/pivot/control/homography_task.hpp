#pragma once
/// @file
/// The homography visual-servo task (paper §Homography-based Visual Servoing Task):
/// G (target pixels → current pixels) and K′ → H = K′⁻¹ G K′ (eq. h_norm) → task error
/// e_t' = [e_v; e_ω] in the camera frame (eq. dc), and the projections P_a / P_b (eq. projection).
/// Pure functions: no allocation, no exceptions.

#include <Eigen/Core>

namespace pivot::control {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Vector7d = Eigen::Matrix<double, 7, 1>;

/// eq. (projection): which 4 of the 6 camera-frame DOF the task controls.
enum class Projection {
  Pa,  ///< [v_x, v_y, v_z, ω_z]
  Pb,  ///< [v_z, ω_x, ω_y, ω_z] (the paper's default, "more stable")
};

/// Scale convention of H (see homography_task.cpp for the justification).
enum class HomographyScale {
  OpenCv,               ///< G as returned by OpenCV, G(2,2) = 1
  MedianSingularValue,  ///< H scaled so that its median singular value is 1 (Benhimane–Malis)
};

enum class TaskStatus {
  Ok = 0,
  NonFiniteInput,    ///< G or K′ contains NaN/Inf
  SingularIntrinsics,///< K′ not invertible
  DegenerateHomography, ///< H singular or its scale cannot be fixed
};
const char* toString(TaskStatus status);

/// The 4×6 selection matrix of eq. (projection).
Eigen::Matrix<double, 4, 6> projectionMatrix(Projection projection);

/// eq. (h_norm) and eq. (dc): e_v = (H − I) m*, [e_ω]× = H − Hᵀ, with e_ω = vee(H − Hᵀ).
/// @param[in] G      projective homography, target pixels → current pixels
/// @param[in] K      intrinsics K′ of the (processed) images
/// @param[in] m_star normalised desired point, default the principal point (0, 0, 1)
/// @param[out] e_t   [e_v; e_ω], camera frame; unchanged on failure
TaskStatus homographyTaskError(const Eigen::Matrix3d& G, const Eigen::Matrix3d& K, Vector6d& e_t,
                               HomographyScale scale = HomographyScale::MedianSingularValue,
                               const Eigen::Vector3d& m_star = Eigen::Vector3d::UnitZ());

}  // namespace pivot::control
