#include <pivot/control/homography_task.hpp>

#include <Eigen/LU>
#include <Eigen/SVD>

#include <cmath>

namespace pivot::control {

// Scale convention (issue 3, item 1): pivot uses HomographyScale::MedianSingularValue by default.
//
// A projective homography is known only up to scale; cv::findHomography fixes it by G(2,2) = 1. The
// Euclidean homography H = R + t nᵀ/d has a fixed scale — its median singular value is 1 (Malis & Vargas
// 2007; Benhimane & Malis 2006 normalise H this way) — so H = K′⁻¹ G K′ / σ₂(K′⁻¹ G K′) recovers it exactly,
// whatever scale (and sign, fixed by det H > 0: both cameras on the same side of the plane) G came with.
// With G(2,2) = 1 instead, H = s · (R + t nᵀ/d) with s = 1 / (K′ H K′⁻¹)(2,2) = 1 / (h₂₂ − (h₂₀ c_x + h₂₁ c_y)/f):
// the equilibrium H = I is unaffected, but away from it e_v = (sH − I) m* gains a spurious (s − 1) m* term — a
// rotation about x or y alone then commands an insertion v_z, by an amount that depends on where the crop put the
// principal point (c_x, c_y of K′). The paper's gains would then mean different things for different crops
// and views. test_homography_task.cpp checks that the median scale is invariant to the scale (and sign) of G
// and gives exactly e_v = (R − I) m* + t (nᵀm*)/d, e_ω = vee(R − Rᵀ) + (n × t)/d, and that the OpenCV scale
// does not (a pure rotation about x with an off-centre principal point gives e_v,z ≠ 0).

const char* toString(Projection projection) {
  switch (projection) {
    case Projection::Pa: return "Pa";
    case Projection::Pb: return "Pb";
  }
  return "unknown projection";
}

const char* toString(TaskStatus status) {
  switch (status) {
    case TaskStatus::Ok: return "ok";
    case TaskStatus::NonFiniteInput: return "non-finite homography, intrinsics or desired point";
    case TaskStatus::SingularIntrinsics: return "intrinsics matrix is not invertible";
    case TaskStatus::DegenerateHomography: return "homography is degenerate (rank < 2 or G(2,2) = 0)";
  }
  return "unknown task status";
}

Eigen::Matrix<double, 4, 6> projectionMatrix(Projection projection) {
  // eq. (projection)
  Eigen::Matrix<double, 4, 6> P = Eigen::Matrix<double, 4, 6>::Zero();
  if (projection == Projection::Pa) {
    P(0, 0) = P(1, 1) = P(2, 2) = 1.0;  // v_x, v_y, v_z
    P(3, 5) = 1.0;                      // ω_z
  } else {
    P(0, 2) = 1.0;                      // v_z
    P(1, 3) = P(2, 4) = P(3, 5) = 1.0;  // ω_x, ω_y, ω_z
  }
  return P;
}

namespace {
bool invertible(const Eigen::Matrix3d& K) {
  const double det_K = K.determinant();
  return std::abs(det_K) > 1e-12 * std::pow(K.cwiseAbs().maxCoeff(), 3) && det_K != 0.0;
}
}  // namespace

TaskStatus normalisedHomography(const Eigen::Matrix3d& G, const Eigen::Matrix3d& K_live,
                                const Eigen::Matrix3d& K_target, Eigen::Matrix3d& H, HomographyScale scale) {
  if (!G.allFinite() || !K_live.allFinite() || !K_target.allFinite()) return TaskStatus::NonFiniteInput;
  if (!invertible(K_live) || !invertible(K_target)) return TaskStatus::SingularIntrinsics;
  Eigen::Matrix3d G_scaled = G;
  if (scale == HomographyScale::OpenCv) {
    if (!(std::abs(G(2, 2)) > 1e-12 * G.cwiseAbs().maxCoeff())) return TaskStatus::DegenerateHomography;
    G_scaled /= G(2, 2);
  }
  Eigen::Matrix3d H_raw = K_live.inverse() * G_scaled * K_target;  // eq. (h_norm), two intrinsics
  if (scale == HomographyScale::MedianSingularValue) {
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(H_raw);
    const Eigen::Vector3d sigma = svd.singularValues();  // descending
    if (!(sigma[1] > 1e-9 * sigma[0])) return TaskStatus::DegenerateHomography;
    H_raw /= sigma[1];
    if (H_raw.determinant() < 0.0) H_raw = -H_raw;  // det(R + t nᵀ/d) = d_current / d_target > 0
  }
  if (!H_raw.allFinite()) return TaskStatus::DegenerateHomography;
  H = H_raw;
  return TaskStatus::Ok;
}

TaskStatus homographyTaskError(const Eigen::Matrix3d& G, const Eigen::Matrix3d& K_live,
                               const Eigen::Matrix3d& K_target, Vector6d& e_t, HomographyScale scale,
                               const Eigen::Vector3d& m_star) {
  if (!m_star.allFinite()) return TaskStatus::NonFiniteInput;
  Eigen::Matrix3d H;
  if (const TaskStatus status = normalisedHomography(G, K_live, K_target, H, scale); status != TaskStatus::Ok) {
    return status;
  }
  // eq. (dc)
  const Eigen::Vector3d e_v = (H - Eigen::Matrix3d::Identity()) * m_star;
  const Eigen::Matrix3d S = H - H.transpose();
  e_t << e_v, S(2, 1), S(0, 2), S(1, 0);
  return TaskStatus::Ok;
}

Eigen::Matrix3d planeHomography(const Eigen::Matrix3d& K_live, const Eigen::Matrix3d& K_target,
                                const Eigen::Matrix3d& R_world_target,
                                const Eigen::Vector3d& p_world_target, const Eigen::Matrix3d& R_world_current,
                                const Eigen::Vector3d& p_world_current, const Eigen::Vector3d& n_world,
                                const Eigen::Vector3d& point_world) {
  // The plane in the target frame: nᵀ X* = d, d > 0.
  Eigen::Vector3d n = R_world_target.transpose() * n_world.normalized();
  double d = n_world.normalized().dot(point_world - p_world_target);
  if (d < 0.0) {
    n = -n;
    d = -d;
  }
  // X_current = R X* + t: the pose of the target camera in the current camera.
  const Eigen::Matrix3d R = R_world_current.transpose() * R_world_target;
  const Eigen::Vector3d t = R_world_current.transpose() * (p_world_target - p_world_current);
  const Eigen::Matrix3d H = R + t * n.transpose() / d;
  return K_live * H * K_target.inverse();
}

}  // namespace pivot::control
