// The RCM Jacobian (eq. dx_RCM) and the task Jacobian (eqs. proj, task_jac) against finite differences on the
// 7-joint LBR and the 6-joint UR5e, and the damped least squares (SVD and Cholesky forms) against closed forms.
#include <pivot/control/damped_least_squares.hpp>
#include <pivot/control/rcm_jacobian.hpp>
#include <pivot/control/svd.hpp>
#include <pivot/robot/endoscope.hpp>
#include <pivot/robot/kinematics.hpp>

#include "jacobian_check.hpp"
#include "test_data.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

namespace pivot::control {
namespace {

constexpr int kSamples = 1000;
constexpr std::uint64_t kSeed = 20240603;  // fixed seed of every sampled test in this file

/// The arms: the LBR Med 7 (n = 7, J_cp 7 × 8) and the UR5e (n = 6, J_cp square).
std::string armUrdf(const std::string& arm) { return arm == "ur5e" ? test::ur5eUrdfPath() : test::urdfPath(); }

class RcmJacobianTest : public ::testing::TestWithParam<std::string> {
 public:
  RcmJacobianTest()
      : model_(robot::loadEndoscopeRobot(armUrdf(GetParam()), robot::tiltEndoscope())),
        data_(model_),
        link_i_(model_.linkId(robot::tiltEndoscope().link_i)),
        link_optical_(model_.linkId(robot::tiltEndoscope().link_optical)),
        J_i_(6, model_.nq()),
        J_ip1_(6, model_.nq()) {}
  int n() const { return model_.nq(); }

  void kinematics(const Eigen::VectorXd& q) {
    ASSERT_EQ(robot::forwardKinematics(model_, data_, q), robot::KinematicsStatus::Ok);
    ASSERT_EQ(robot::linkJacobian(model_, data_, link_i_, J_i_), robot::KinematicsStatus::Ok);
    ASSERT_EQ(robot::linkJacobian(model_, data_, link_optical_, J_ip1_), robot::KinematicsStatus::Ok);
  }
  Eigen::Vector3d x_i() const { return data_.linkPose(link_i_).translation(); }
  Eigen::Vector3d x_ip1() const { return data_.linkPose(link_optical_).translation(); }

  robot::RobotModel model_;
  robot::KinematicsData data_;
  robot::LinkId link_i_, link_optical_;
  LinkJacobian J_i_, J_ip1_;
};

TEST_P(RcmJacobianTest, RcmJacobianMatchesFiniteDifferencesOfTheRcmPoint) {
  // Samples of [q; λ]: q over the joint limits, λ over [0, 1].
  Eigen::VectorXd lower(n() + 1), upper(n() + 1);
  lower << model_.positionLower(), 0.0;
  upper << model_.positionUpper(), 1.0;
  const auto samples = test::uniformSamples(lower, upper, kSamples, kSeed);
  const auto rcm_point = [&](const Eigen::VectorXd& q_lambda) {
    kinematics(q_lambda.head(n()));
    return Eigen::VectorXd(rcmPoint(x_i(), x_ip1(), q_lambda[n()]));  // eq. (lambda)
  };
  const auto rcm_jacobian = [&](const Eigen::VectorXd& q_lambda) {
    kinematics(q_lambda.head(n()));
    const RcmJacobian J = rcmJacobian(J_i_, J_ip1_, x_i(), x_ip1(), q_lambda[n()]);  // eq. (dx_RCM)
    EXPECT_EQ(J.cols(), n() + 1);
    return Eigen::MatrixXd(J);
  };
  EXPECT_TRUE(test::checkJacobian(samples, rcm_point, rcm_jacobian, 1e-7));
}

// J_t maps q̇ to the selected rows of the camera body twist. At each sample q₀ the function
// f(q) = P [ᶜR_W(q₀) (x_{i+1}(q) − x_{i+1}(q₀)); log(ᶜR_W(q₀) ᵂR_C(q))] has the Jacobian J_t(q₀) at q₀.
void checkTaskJacobian(RcmJacobianTest& fixture, Projection projection) {
  const auto samples =
      test::uniformSamples(fixture.model_.positionLower(), fixture.model_.positionUpper(), kSamples, kSeed + 1);
  const Eigen::Matrix<double, 4, 6> P = projectionMatrix(projection);
  double worst = 0.0;
  for (const Eigen::VectorXd& q0 : samples) {
    fixture.kinematics(q0);
    const Eigen::Isometry3d T0 = fixture.data_.linkPose(fixture.link_optical_);
    const TaskJacobian J_t = taskJacobian(projection, T0.linear(), fixture.J_ip1_);
    EXPECT_EQ(J_t.cols(), fixture.n());
    const auto body_displacement = [&](const Eigen::VectorXd& q) {
      EXPECT_EQ(robot::forwardKinematics(fixture.model_, fixture.data_, q), robot::KinematicsStatus::Ok);
      const Eigen::Isometry3d T = fixture.data_.linkPose(fixture.link_optical_);
      const Eigen::AngleAxisd dR(T0.linear().transpose() * T.linear());
      Vector6d twist;
      twist << T0.linear().transpose() * (T.translation() - T0.translation()), dR.angle() * dR.axis();
      return Eigen::VectorXd(P * twist);
    };
    const auto analytic = [&](const Eigen::VectorXd&) { return Eigen::MatrixXd(J_t); };
    const auto result = test::checkJacobian({q0}, body_displacement, analytic, 1e-7);
    ASSERT_TRUE(result) << toString(projection);
    const Eigen::MatrixXd numeric = test::numericJacobian(body_displacement, q0);
    worst = std::max(worst, (numeric - Eigen::MatrixXd(J_t)).cwiseAbs().maxCoeff());
  }
  std::cout << "[ task Jacobian " << toString(projection) << ", n = " << fixture.n() << " ] max |J_t - J_numeric| = " << worst << " over "
            << samples.size() << " samples\n";
}

TEST_P(RcmJacobianTest, TaskJacobianPbMatchesFiniteDifferencesOfTheCameraBodyMotion) {
  checkTaskJacobian(*this, Projection::Pb);
}

TEST_P(RcmJacobianTest, TaskJacobianPaMatchesFiniteDifferencesOfTheCameraBodyMotion) {
  checkTaskJacobian(*this, Projection::Pa);
}

TEST_P(RcmJacobianTest, CompositeJacobianStacksTaskAndRcmRows) {
  kinematics(robot::startConfiguration(model_, robot::tiltEndoscope()));
  const RcmJacobian J_rcm = rcmJacobian(J_i_, J_ip1_, x_i(), x_ip1(), 0.3);
  const TaskJacobian J_t = taskJacobian(Projection::Pb, data_.linkPose(link_optical_).linear(), J_ip1_);
  const CompositeJacobian J_cp = compositeJacobian(J_t, J_rcm);  // eq. (task_jac)
  ASSERT_EQ(J_cp.rows(), 7);
  ASSERT_EQ(J_cp.cols(), n() + 1);
  EXPECT_EQ(Eigen::MatrixXd(J_cp.topLeftCorner(4, n())), Eigen::MatrixXd(J_t));
  EXPECT_EQ(Vector4d(J_cp.topRightCorner<4, 1>()), Vector4d::Zero());
  EXPECT_EQ(Eigen::MatrixXd(J_cp.bottomRows<3>()), Eigen::MatrixXd(J_rcm));
  if (n() != 7) return;
  // The reference's singular values at q0, λ = 1 (docs/method.md, computed independently).
  const CompositeJacobian J_cp1 = compositeJacobian(J_t, rcmJacobian(J_i_, J_ip1_, x_i(), x_ip1(), 1.0));
  Vector7d expected;
  expected << 2.0951, 1.9030, 1.4649, 0.4573, 0.2979, 0.1951, 0.1381;
  const Eigen::JacobiSVD<CompositeJacobian> svd(J_cp1);  // singular values only
  EXPECT_LT((svd.singularValues() - expected).cwiseAbs().maxCoeff(), 1e-4) << svd.singularValues().transpose();
}

TEST_P(RcmJacobianTest, LambdaFeedbackProjectsTheTrocarOntoTheShaft) {
  kinematics(robot::startConfiguration(model_, robot::tiltEndoscope()));
  const Eigen::Vector3d shaft = x_ip1() - x_i();
  EXPECT_NEAR(shaft.norm(), 0.2874, 1e-4);  // L of the tilt scope (docs/method.md)
  const Eigen::Vector3d lateral = shaft.unitOrthogonal() * 0.003;
  for (const double lambda : {0.0, 0.25, 0.6, 1.0, 1.3}) {
    const Eigen::Vector3d trocar = rcmPoint(x_i(), x_ip1(), lambda) + lateral;
    EXPECT_NEAR(lambdaFromTrocar(x_i(), x_ip1(), trocar), lambda, 1e-12);
    // The RCM point is then the closest shaft point: e_RCM ⊥ shaft.
    EXPECT_NEAR((trocar - rcmPoint(x_i(), x_ip1(), lambdaFromTrocar(x_i(), x_ip1(), trocar))).dot(shaft), 0.0,
                1e-15);
  }
}

INSTANTIATE_TEST_SUITE_P(Arms, RcmJacobianTest, ::testing::Values("lbr", "ur5e"));

// The SVDs in this file are of the controller's own matrix types (CompositeJacobian, RcmJacobian and the
// 4-row block), compiled once in src/control/svd.cpp (pivot/control/svd.hpp): each JacobiSVD instantiation
// costs tens of seconds of compile time.
TEST(DampedLeastSquares, MatchesTheClosedFormsAndThePseudoInverse) {
  std::mt19937_64 rng(5);  // fixed seed
  std::normal_distribution<double> normal;
  for (int trial = 0; trial < 50; ++trial) {
    CompositeJacobian J(7, 8);
    for (Eigen::Index k = 0; k < J.size(); ++k) J.data()[k] = normal(rng);
    Vector7d b;
    for (Eigen::Index k = 0; k < b.size(); ++k) b[k] = normal(rng);
    const Eigen::JacobiSVD<CompositeJacobian> svd(J, Eigen::ComputeFullU | Eigen::ComputeFullV);
    // μ > 0: J^# b = Jᵀ (J Jᵀ + μ² I)⁻¹ b.
    const double mu = 0.3;
    UnknownVector x(8);
    dampedLeastSquaresSolve(svd, mu, b, x);
    const Vector7d y = (J * J.transpose() + mu * mu * Eigen::Matrix<double, 7, 7>::Identity()).ldlt().solve(b);
    EXPECT_LT((x - J.transpose() * y).norm(), 1e-10);
    // μ = 0: the Moore–Penrose pseudo-inverse, for a full-row-rank J the minimum-norm exact solution
    // Jᵀ (J Jᵀ)⁻¹ b (a closed form, not through the SVD).
    dampedLeastSquaresSolve(svd, 0.0, b, x);
    const Vector7d y0 = (J * J.transpose()).eval().ldlt().solve(b);
    EXPECT_LT((x - J.transpose() * y0).norm(), 1e-10);
    EXPECT_LT((J * x - b).norm(), 1e-10);
  }
}

// The Cholesky form is the same damped least squares as the SVD form, for the 7 × (n + 1) shapes of J_cp
// (n = 6: square; n = 7; n = 12) and the 3 × (n + 1), 4 × (n + 1) of the RCM-priority step.
template <int Rows>
void checkCholeskyForm(int cols, std::mt19937_64& rng) {
  std::normal_distribution<double> normal;
  using Wide = Eigen::Matrix<double, Rows, Eigen::Dynamic, Eigen::ColMajor, Rows, kMaxUnknowns>;
  Wide J(Rows, cols);
  for (Eigen::Index k = 0; k < J.size(); ++k) J.data()[k] = normal(rng);
  Eigen::Matrix<double, Rows, 1> b;
  for (Eigen::Index k = 0; k < b.size(); ++k) b[k] = normal(rng);
  const Eigen::JacobiSVD<Wide> svd(J, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::LLT<Eigen::Matrix<double, Rows, Rows>> llt;
  for (const double mu : {5e-4, 0.3}) {
    UnknownVector x_svd(cols), x_llt(cols);
    dampedLeastSquaresSolve(svd, mu, b, x_svd);
    ASSERT_TRUE(dampedLeastSquaresSolveCholesky(J, mu, b, x_llt, llt));
    // Rounding of the normal equations grows with the squared condition number of J Jᵀ + μ² I.
    const double sigma_max = svd.singularValues()[0];
    const double sigma_min = std::max(svd.singularValues()[Rows - 1], mu);
    const double condition2 = (sigma_max * sigma_max + mu * mu) / (sigma_min * sigma_min);
    EXPECT_LT((x_svd - x_llt).norm(), 1e-14 * condition2 * (1.0 + x_svd.norm()))
        << Rows << " x " << cols << ", mu " << mu << ", cond^2 " << condition2;
  }
}

TEST(DampedLeastSquares, CholeskyFormEqualsTheSvdForm) {
  std::mt19937_64 rng(17);  // fixed seed
  for (int trial = 0; trial < 50; ++trial) {
    for (const int n : {6, 7, 12}) {
      checkCholeskyForm<7>(n + 1, rng);
      checkCholeskyForm<4>(n + 1, rng);
      checkCholeskyForm<3>(n + 1, rng);
    }
  }
  // μ = 0 and a rank-deficient J: no Cholesky factor; the caller falls back to the SVD form.
  Eigen::Matrix<double, 7, Eigen::Dynamic, Eigen::ColMajor, 7, kMaxUnknowns> J = Eigen::MatrixXd::Zero(7, 7);
  J(0, 0) = 1.0;
  Eigen::LLT<Eigen::Matrix<double, 7, 7>> llt;
  UnknownVector x = UnknownVector::Constant(7, 42.0);
  EXPECT_FALSE(dampedLeastSquaresSolveCholesky(J, 0.0, Vector7d::Ones(), x, llt));
  EXPECT_EQ(x, UnknownVector::Constant(7, 42.0));  // unchanged
}

}  // namespace
}  // namespace pivot::control
