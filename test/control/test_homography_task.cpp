// The homography task: conventions of G and H, the scale convention, eq. (dc), eq. (projection).
#include <pivot/control/homography_task.hpp>

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <iostream>
#include <random>
#include <vector>

#include <Eigen/SVD>

namespace pivot::control {
namespace {

// The tilt scope's processed-image intrinsics (docs/method.md, consistent K′): an off-centre principal point.
Eigen::Matrix3d tiltIntrinsics() {
  Eigen::Matrix3d K;
  K << 386.172, 0.0, 164.881, 0.0, 390.572, 135.814, 0.0, 0.0, 1.0;
  return K;
}

Eigen::Matrix3d randomRotation(std::mt19937_64& rng, double max_angle) {
  std::normal_distribution<double> normal;
  const Eigen::Vector3d axis = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
  const double angle = std::uniform_real_distribution<double>(-max_angle, max_angle)(rng);
  return Eigen::AngleAxisd(angle, axis).toRotationMatrix();
}

Eigen::Vector3d uniformVector(std::mt19937_64& rng, double half_width) {
  std::uniform_real_distribution<double> u(-half_width, half_width);
  return {u(rng), u(rng), u(rng)};
}

Eigen::Vector3d vee(const Eigen::Matrix3d& S) { return {S(2, 1), S(0, 2), S(1, 0)}; }

// A random scene: the target camera at the origin looking along +z at a tilted plane ~0.1 m away, and a current
// camera displaced and rotated around it.
struct Scene {
  Eigen::Matrix3d R_wt, R_wc;
  Eigen::Vector3d p_wt, p_wc, n_w, point_w;
};

Scene randomScene(std::mt19937_64& rng) {
  Scene s;
  s.R_wt = randomRotation(rng, 3.0);
  s.p_wt = uniformVector(rng, 1.0);
  s.n_w = s.R_wt * (Eigen::Vector3d(0, 0, -1) + uniformVector(rng, 0.3)).normalized();
  s.point_w = s.p_wt + s.R_wt * Eigen::Vector3d(0.0, 0.0, 0.1);
  s.R_wc = s.R_wt * randomRotation(rng, 0.3);
  s.p_wc = s.p_wt + s.R_wt * uniformVector(rng, 0.02);
  return s;
}

TEST(Projection, SelectsThePapersRows) {
  Vector6d e;
  e << 1, 2, 3, 4, 5, 6;  // [vx vy vz wx wy wz]
  EXPECT_EQ(Vector4d(projectionMatrix(Projection::Pa) * e), Vector4d(1, 2, 3, 6));
  EXPECT_EQ(Vector4d(projectionMatrix(Projection::Pb) * e), Vector4d(3, 4, 5, 6));
  EXPECT_STREQ(toString(Projection::Pb), "Pb");
}

TEST(PlaneHomography, MapsTargetPixelsToCurrentPixels) {
  std::mt19937_64 rng(7);  // fixed seed
  const Eigen::Matrix3d K = tiltIntrinsics();
  for (int trial = 0; trial < 200; ++trial) {
    const Scene s = randomScene(rng);
    const Eigen::Matrix3d G = planeHomography(K, K, s.R_wt, s.p_wt, s.R_wc, s.p_wc, s.n_w, s.point_w);
    // Points on the plane, projected into both cameras.
    const Eigen::Vector3d n = s.n_w.normalized();
    const Eigen::Vector3d u = n.unitOrthogonal(), v = n.cross(u);
    for (int k = 0; k < 5; ++k) {
      const Eigen::Vector2d ab = uniformVector(rng, 0.02).head<2>();
      const Eigen::Vector3d X = s.point_w + ab[0] * u + ab[1] * v;
      const Eigen::Vector3d X_t = s.R_wt.transpose() * (X - s.p_wt);
      const Eigen::Vector3d X_c = s.R_wc.transpose() * (X - s.p_wc);
      const Eigen::Vector3d p_t = K * X_t / X_t.z();
      const Eigen::Vector3d p_c = K * X_c / X_c.z();
      const Eigen::Vector3d mapped = G * p_t;
      EXPECT_LT((mapped.hnormalized() - p_c.hnormalized()).norm(), 1e-8) << "trial " << trial;
      // eq. (h_norm) with the natural scale: Z/Z* m = H m*.
      Eigen::Matrix3d H;
      ASSERT_EQ(normalisedHomography(G, K, K, H), TaskStatus::Ok);
      EXPECT_LT((H * (X_t / X_t.z()) - (X_c.z() / X_t.z()) * (X_c / X_c.z())).norm(), 1e-9);
    }
  }
}

TEST(HomographyTask, MedianScaleRecoversTheEuclideanHomographyForAnyScaleOfG) {
  std::mt19937_64 rng(11);  // fixed seed
  const Eigen::Matrix3d K = tiltIntrinsics();
  for (int trial = 0; trial < 200; ++trial) {
    const Scene s = randomScene(rng);
    const Eigen::Matrix3d G = planeHomography(K, K, s.R_wt, s.p_wt, s.R_wc, s.p_wc, s.n_w, s.point_w);
    // Ground truth from the geometry: X_c = R X* + t, plane nᵀX* = d in the target frame.
    const Eigen::Matrix3d R = s.R_wc.transpose() * s.R_wt;
    const Eigen::Vector3d t = s.R_wc.transpose() * (s.p_wt - s.p_wc);
    Eigen::Vector3d n = s.R_wt.transpose() * s.n_w.normalized();
    double d = s.n_w.normalized().dot(s.point_w - s.p_wt);
    if (d < 0) {
      n = -n;
      d = -d;
    }
    const Eigen::Vector3d m_star = Eigen::Vector3d::UnitZ();
    Vector6d expected;
    expected << (R - Eigen::Matrix3d::Identity()) * m_star + t * n.dot(m_star) / d,
        vee(R - R.transpose()) + n.cross(t) / d;
    for (const double c : {1.0, 3.7, -0.02, 1e3}) {
      Vector6d e_t;
      ASSERT_EQ(homographyTaskError(c * G, K, K, e_t), TaskStatus::Ok);
      EXPECT_LT((e_t - expected).norm(), 1e-9) << "trial " << trial << " scale " << c;
    }
  }
}

TEST(HomographyTask, OpenCvScaleDependsOnThePrincipalPointMedianScaleDoesNot) {
  // A pure rotation of 0.1 rad about the camera x axis: the true e_v,z = cos(0.1) − 1 ≈ −0.005.
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const double expected_vz = std::cos(0.1) - 1.0;
  for (const double cy : {0.0, 135.814, 300.0}) {
    Eigen::Matrix3d K = tiltIntrinsics();
    K(1, 2) = cy;
    const Eigen::Matrix3d G = (K * R * K.inverse() / 0.37).eval();  // some arbitrary estimator scale
    Vector6d e_median, e_opencv;
    ASSERT_EQ(homographyTaskError(G, K, K, e_median, HomographyScale::MedianSingularValue), TaskStatus::Ok);
    ASSERT_EQ(homographyTaskError(G, K, K, e_opencv, HomographyScale::OpenCv), TaskStatus::Ok);
    EXPECT_NEAR(e_median[2], expected_vz, 1e-12) << "cy " << cy;
    EXPECT_NEAR(e_median[3], 2.0 * std::sin(0.1), 1e-12);
    // G(2,2) = 1 scales H by 1/(cos θ − sin θ c_y/f_y): a spurious first-order insertion command.
    const double s = 1.0 / (std::cos(0.1) - std::sin(0.1) * cy / K(1, 1));
    EXPECT_NEAR(e_opencv[2], s * std::cos(0.1) - 1.0, 1e-12);
    if (cy > 0.0) {
      EXPECT_GT(std::abs(e_opencv[2] - expected_vz), 0.03) << "cy " << cy;
    }
  }
}

TEST(HomographyTask, SignDrivesTheCameraBackToTheTarget) {
  // Camera displaced by +δ along its x axis, plane fronto-parallel at d: e_v = (−δ/d, 0, 0).
  const Eigen::Matrix3d K = tiltIntrinsics();
  const double delta = 0.004, d = 0.08;
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  const Eigen::Matrix3d G = planeHomography(K, K, I, Eigen::Vector3d::Zero(), I, Eigen::Vector3d(delta, 0, 0),
                                            Eigen::Vector3d::UnitZ(), Eigen::Vector3d(0, 0, d));
  Vector6d e_t;
  ASSERT_EQ(homographyTaskError(G, K, K, e_t), TaskStatus::Ok);
  EXPECT_NEAR(e_t[0], -delta / d, 1e-12);
  EXPECT_NEAR(e_t[1], 0.0, 1e-12);
  EXPECT_NEAR(e_t[2], 0.0, 1e-12);
  EXPECT_NEAR(e_t[4], -delta / d, 1e-12);  // ω_y: the pivoting direction that re-centres the view
  // At the target, G = I and the error vanishes.
  ASSERT_EQ(homographyTaskError(I, K, K, e_t), TaskStatus::Ok);
  EXPECT_LT(e_t.norm(), 1e-15);
}

TEST(HomographyTask, RejectsBadInputWithoutTouchingTheOutput) {
  const Eigen::Matrix3d K = tiltIntrinsics();
  Vector6d e_t = Vector6d::Constant(42.0);
  Eigen::Matrix3d G = Eigen::Matrix3d::Identity();
  G(0, 1) = std::nan("");
  EXPECT_EQ(homographyTaskError(G, K, K, e_t), TaskStatus::NonFiniteInput);
  EXPECT_EQ(homographyTaskError(Eigen::Matrix3d::Identity(), Eigen::Matrix3d::Zero(), K, e_t),
            TaskStatus::SingularIntrinsics);
  Eigen::Matrix3d rank1 = Eigen::Matrix3d::Zero();
  rank1(0, 0) = 1.0;
  EXPECT_EQ(homographyTaskError(rank1, K, K, e_t), TaskStatus::DegenerateHomography);
  Eigen::Matrix3d g22_zero = Eigen::Matrix3d::Identity();
  g22_zero(2, 2) = 0.0;
  EXPECT_EQ(homographyTaskError(g22_zero, K, K, e_t, HomographyScale::OpenCv), TaskStatus::DegenerateHomography);
  EXPECT_EQ(homographyTaskError(Eigen::Matrix3d::Identity(), K, K, e_t, HomographyScale::MedianSingularValue,
                                Eigen::Vector3d(0, std::nan(""), 1)),
            TaskStatus::NonFiniteInput);
  EXPECT_EQ(e_t, Vector6d::Constant(42.0));
  EXPECT_STREQ(toString(TaskStatus::Ok), "ok");
}

// ---------------------------------------------------------------- two intrinsics (H = K′_live⁻¹ G K′_target)

/// K′ of a crop of the raw frame: the crop's top-left corner (x0, y0) in raw pixels, rescaled by s to the processed
/// size (the half-pixel convention of vision::cropIntrinsics does not matter here; any two K′ do).
Eigen::Matrix3d cropIntrinsics(const Eigen::Matrix3d& K_raw, double x0, double y0, double s) {
  Eigen::Matrix3d K = K_raw;
  K(0, 0) *= s;
  K(1, 1) *= s;
  K(0, 2) = s * (K_raw(0, 2) - x0);
  K(1, 2) = s * (K_raw(1, 2) - y0);
  return K;
}

/// G from point correspondences (normalised DLT, exact data): p_live ∝ G p_target.
Eigen::Matrix3d homographyFromPoints(const std::vector<Eigen::Vector2d>& target, const std::vector<Eigen::Vector2d>& live) {
  Eigen::MatrixXd A(2 * target.size(), 9);
  for (std::size_t k = 0; k < target.size(); ++k) {
    const double x = target[k].x(), y = target[k].y(), u = live[k].x(), v = live[k].y();
    A.row(static_cast<Eigen::Index>(2 * k)) << -x, -y, -1, 0, 0, 0, u * x, u * y, u;
    A.row(static_cast<Eigen::Index>(2 * k + 1)) << 0, 0, 0, -x, -y, -1, v * x, v * y, v;
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
  const Eigen::VectorXd h = svd.matrixV().col(8);
  Eigen::Matrix3d G;
  G << h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8];
  return G;
}

TEST(HomographyTask, TwoCropsNeedBothIntrinsics) {
  // The raw tilt-scope frame (1000 × 1000) cropped twice: the target view with the circle where the stored view
  // had it, the live frame with another crop (the circle moved, the crop rescaled). Synthetic points on a plane
  // seen from a known camera motion give G; only H = K′_live⁻¹ G K′_target recovers the geometry's task error.
  Eigen::Matrix3d K_raw;
  K_raw << 1023.50924, 0.0, 503.74181, 0.0, 1030.38833, 519.45660, 0.0, 0.0, 1.0;
  const Eigen::Matrix3d K_target = cropIntrinsics(K_raw, 180.0, 200.0, 320.0 / 640.0);
  const Eigen::Matrix3d K_live = cropIntrinsics(K_raw, 230.0, 160.0, 320.0 / 560.0);
  std::mt19937_64 rng(29);  // fixed seed
  double worst_both = 0.0, best_single = 1e9;
  for (int trial = 0; trial < 100; ++trial) {
    const Scene s = randomScene(rng);
    const Eigen::Vector3d n_w = s.n_w.normalized();
    const Eigen::Vector3d u = n_w.unitOrthogonal(), v = n_w.cross(u);
    std::vector<Eigen::Vector2d> p_target, p_live;
    for (int k = 0; k < 12; ++k) {
      const Eigen::Vector2d ab = uniformVector(rng, 0.02).head<2>();
      const Eigen::Vector3d X = s.point_w + ab[0] * u + ab[1] * v;
      p_target.push_back((K_target * (s.R_wt.transpose() * (X - s.p_wt))).hnormalized());
      p_live.push_back((K_live * (s.R_wc.transpose() * (X - s.p_wc))).hnormalized());
    }
    const Eigen::Matrix3d G = homographyFromPoints(p_target, p_live);
    const Eigen::Matrix3d G_exact = planeHomography(K_live, K_target, s.R_wt, s.p_wt, s.R_wc, s.p_wc, s.n_w, s.point_w);
    ASSERT_LT((G / G(2, 2) - G_exact / G_exact(2, 2)).cwiseAbs().maxCoeff(), 1e-6 * G_exact.cwiseAbs().maxCoeff());

    // The geometry's task error (as in MedianScaleRecoversTheEuclideanHomographyForAnyScaleOfG).
    const Eigen::Matrix3d R = s.R_wc.transpose() * s.R_wt;
    const Eigen::Vector3d t = s.R_wc.transpose() * (s.p_wt - s.p_wc);
    Eigen::Vector3d n = s.R_wt.transpose() * n_w;
    double d = n_w.dot(s.point_w - s.p_wt);
    if (d < 0) {
      n = -n;
      d = -d;
    }
    Vector6d expected;
    expected << (R - Eigen::Matrix3d::Identity()) * Eigen::Vector3d::UnitZ() + t * n.z() / d,
        vee(R - R.transpose()) + n.cross(t) / d;

    Vector6d e_both, e_live_only, e_target_only;
    ASSERT_EQ(homographyTaskError(G, K_live, K_target, e_both), TaskStatus::Ok);
    ASSERT_EQ(homographyTaskError(G, K_live, K_live, e_live_only), TaskStatus::Ok);
    ASSERT_EQ(homographyTaskError(G, K_target, K_target, e_target_only), TaskStatus::Ok);
    worst_both = std::max(worst_both, (e_both - expected).norm());
    best_single = std::min({best_single, (e_live_only - expected).norm(), (e_target_only - expected).norm()});
  }
  std::cout << "[ two intrinsics ] |e - e_true|: both K' max " << worst_both << ", one K' for both images min "
            << best_single << " over 100 scenes\n";
  EXPECT_LT(worst_both, 1e-7);
  EXPECT_GT(best_single, 0.05);

  // At the goal (the live camera is the target camera) G = K′_live K′_target⁻¹ ≠ I: with both intrinsics the
  // error is zero, with one K′ the servo would be driven away from the view it should hold.
  const Eigen::Matrix3d G_goal = K_live * K_target.inverse();
  Vector6d e;
  ASSERT_EQ(homographyTaskError(G_goal, K_live, K_target, e), TaskStatus::Ok);
  EXPECT_LT(e.norm(), 1e-12);
  ASSERT_EQ(homographyTaskError(G_goal, K_live, K_live, e), TaskStatus::Ok);
  EXPECT_GT(e.norm(), 0.05);
  // Swapped intrinsics are wrong too: the order is (K′_live, K′_target).
  ASSERT_EQ(homographyTaskError(G_goal, K_target, K_live, e), TaskStatus::Ok);
  EXPECT_GT(e.norm(), 0.05);
  // A singular target intrinsics matrix is refused like a singular live one.
  EXPECT_EQ(homographyTaskError(G_goal, K_live, Eigen::Matrix3d::Zero(), e), TaskStatus::SingularIntrinsics);
}

}  // namespace
}  // namespace pivot::control
