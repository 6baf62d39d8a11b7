#pragma once
/// @file
/// The homography visual-servo task (paper §Homography-based Visual Servoing Task):
/// G (target pixels → live pixels) and the two images' intrinsics → H = K′_live⁻¹ G K′_target (eq. h_norm) →
/// task error e_t' = [e_v; e_ω] in the camera frame (eq. dc), and the projections P_a / P_b (eq. projection).
/// Pure functions: no allocation, no exceptions.
///
/// Convention (tested in test/control/test_homography_task.cpp; docs/method.md §homography-direction, §D13):
///  - "target" is the stored view the servo drives back to (camera C*, its processed image's K′_target — the
///    View::K it was captured with); "live" is the current frame (camera C, its processed image's K′_live).
///    The two differ whenever the crop of the field-of-view circle differs between the frames.
///  - G maps target pixels to live pixels: p_live ∝ G p_target (as cv::findHomography(target, live) returns it).
///  - For the plane nᵀ X* = d (n, d in C*) and X_C = R X* + t ((R, t) the pose of C* in C):
///      H = R + t nᵀ / d,   G = K′_live H K′_target⁻¹,   so H = K′_live⁻¹ G K′_target.
///    Using one K′ for both images is right only while both crops are the same.
/// The resulting e_t' = [e_v; e_ω] is, up to the gains, the camera velocity (camera frame, [v; ω]) that
/// drives C back to C*: a camera displaced by +δ along x gives e_v,x = −δ/d.

#include <Eigen/Core>

namespace pivot::control {

using Vector4d = Eigen::Matrix<double, 4, 1>;
using Vector6d = Eigen::Matrix<double, 6, 1>;
using Vector7d = Eigen::Matrix<double, 7, 1>;
using Vector8d = Eigen::Matrix<double, 8, 1>;

/// eq. (projection): which 4 of the 6 camera-frame DOF the task controls.
enum class Projection {
  Pa,  ///< [v_x, v_y, v_z, ω_z]
  Pb,  ///< [v_z, ω_x, ω_y, ω_z] (the paper's default, "more stable")
};
const char* toString(Projection projection);

/// Scale convention of H. pivot's default is MedianSingularValue; see homography_task.cpp for the
/// justification and test_homography_task.cpp for the test.
enum class HomographyScale {
  OpenCv,               ///< G scaled so that G(2,2) = 1, as cv::findHomography returns it (the authors' code)
  MedianSingularValue,  ///< H scaled so that its median singular value is 1 and det H > 0 (Benhimane–Malis)
};

enum class TaskStatus {
  Ok = 0,
  NonFiniteInput,        ///< G, K′_live, K′_target or m* contains NaN/Inf
  SingularIntrinsics,    ///< K′_live or K′_target not invertible
  DegenerateHomography,  ///< H singular (rank < 2) or G(2,2) = 0 under HomographyScale::OpenCv
};
const char* toString(TaskStatus status);

/// The 4×6 selection matrix of eq. (projection): P e_t' picks the controlled rows, in the order of the
/// Projection's documentation.
Eigen::Matrix<double, 4, 6> projectionMatrix(Projection projection);

/// The normalised homography H = K′_live⁻¹ G K′_target (eq. h_norm), scaled by @p scale.
/// @param[in]  G         target pixels → live pixels (any non-zero scale)
/// @param[in]  K_live    K′ of the live (current) processed image
/// @param[in]  K_target  K′ of the target view's processed image
/// @param[out] H         unchanged on failure
TaskStatus normalisedHomography(const Eigen::Matrix3d& G, const Eigen::Matrix3d& K_live,
                                const Eigen::Matrix3d& K_target, Eigen::Matrix3d& H,
                                HomographyScale scale = HomographyScale::MedianSingularValue);

/// eq. (h_norm) and eq. (dc): e_v = (H − I) m*, [e_ω]× = H − Hᵀ, with e_ω = vee(H − Hᵀ)
/// = (S₂₁, S₀₂, S₁₀) of S = H − Hᵀ (twice the usual vee of the skew part, as in the paper and the authors' code).
/// @param[in] G         projective homography, target pixels → live pixels (any non-zero scale)
/// @param[in] K_live    K′ of the live (current) processed image
/// @param[in] K_target  K′ of the target view's processed image (View::K)
/// @param[out] e_t      [e_v; e_ω], camera frame, dimensionless; unchanged on failure
/// @param[in] scale     scale convention of H
/// @param[in] m_star    normalised desired point (target image), default the principal point (0, 0, 1)
TaskStatus homographyTaskError(const Eigen::Matrix3d& G, const Eigen::Matrix3d& K_live,
                               const Eigen::Matrix3d& K_target, Vector6d& e_t,
                               HomographyScale scale = HomographyScale::MedianSingularValue,
                               const Eigen::Vector3d& m_star = Eigen::Vector3d::UnitZ());

/// The exact projective homography between two camera poses viewing a plane (for tests, simulation and
/// ground truth): G = K′_live (R + t nᵀ/d) K′_target⁻¹ with (R, t) the pose of the target camera in the live
/// (current) camera.
/// @param[in] K_live, K_target                  intrinsics of the live and of the target image
/// @param[in] R_world_target, p_world_target    target camera pose (camera → world)
/// @param[in] R_world_current, p_world_current  live camera pose (camera → world)
/// @param[in] n_world, point_world  the plane: normal and one point on it, world frame
/// @return G mapping target pixels to live pixels; its H = K′_live⁻¹ G K′_target has median singular value 1.
/// @warning both cameras must be on the same side of the plane and not on it.
Eigen::Matrix3d planeHomography(const Eigen::Matrix3d& K_live, const Eigen::Matrix3d& K_target,
                                const Eigen::Matrix3d& R_world_target,
                                const Eigen::Vector3d& p_world_target, const Eigen::Matrix3d& R_world_current,
                                const Eigen::Vector3d& p_world_current, const Eigen::Vector3d& n_world,
                                const Eigen::Vector3d& point_world);

}  // namespace pivot::control
