// startConfiguration(): the authors' q0 for their LBR, else an inverse-kinematics start pose with the shaft
// vertical above the trocar (see endoscope.hpp for the derivation).
#include <pivot/robot/endoscope.hpp>
#include <pivot/robot/kinematics.hpp>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <Eigen/SVD>

#include <cmath>
#include <limits>
#include <random>
#include <string>

namespace pivot::robot {
namespace {

bool isAuthorsArm(const RobotModel& model) {
  if (model.nq() != 7) return false;
  for (int j = 0; j < 7; ++j) {
    if (model.jointNames()[static_cast<std::size_t>(j)] != "lbr_A" + std::to_string(j + 1)) return false;
  }
  return true;
}

Eigen::Vector3d rotationLog(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

/// Damped Newton on the optical frame's pose error (world frame, rows [v; ω]). @return true when met to 1e-10.
bool solvePose(const RobotModel& model, KinematicsData& data, LinkId camera, const Eigen::Isometry3d& target,
               Eigen::VectorXd& q) {
  const int n = model.nq();
  Eigen::Matrix<double, 6, Eigen::Dynamic> J(6, n);
  for (int iteration = 0; iteration < 100; ++iteration) {
    if (forwardKinematics(model, data, q) != KinematicsStatus::Ok) return false;
    const Eigen::Isometry3d& T = data.linkPose(camera);
    Eigen::Matrix<double, 6, 1> e;
    e << target.translation() - T.translation(), rotationLog(target.linear() * T.linear().transpose());
    if (e.head<3>().norm() < 1e-10 && e.tail<3>().norm() < 1e-10) return true;
    linkJacobian(model, data, camera, J);
    const double mu2 = 1e-6;
    const Eigen::Matrix<double, 6, 6> A = J * J.transpose() + mu2 * Eigen::Matrix<double, 6, 6>::Identity();
    Eigen::VectorXd dq = J.transpose() * A.ldlt().solve(e);
    const double norm = dq.norm();
    if (norm > 0.5) dq *= 0.5 / norm;  // trust region: no jumps across the workspace
    q += dq;
    if (!q.allFinite()) return false;
  }
  return false;
}

/// Revolute angles moved by multiples of 2π towards 0 while they stay inside the limits.
void wrapTowardsZero(const RobotModel& model, Eigen::VectorXd& q) {
  for (int j = 0; j < model.nq(); ++j) {
    const double lower = model.positionLower()[j], upper = model.positionUpper()[j];
    const double wrapped = std::remainder(q[j], 2.0 * M_PI);  // in [−π, π]
    for (const double candidate : {wrapped, wrapped + 2.0 * M_PI, wrapped - 2.0 * M_PI}) {
      if (candidate >= lower && candidate <= upper) {
        q[j] = candidate;
        break;
      }
    }
  }
}

double jointMargin(const RobotModel& model, int j) {
  const double range = model.positionUpper()[j] - model.positionLower()[j];
  return std::isfinite(range) ? std::min(0.5, 0.1 * range) : 0.0;
}

bool insideWithMargin(const RobotModel& model, const Eigen::VectorXd& q) {
  for (int j = 0; j < model.nq(); ++j) {
    const double margin = jointMargin(model, j);
    if (!(q[j] >= model.positionLower()[j] + margin && q[j] <= model.positionUpper()[j] - margin)) return false;
  }
  return true;
}

/// The arm stays clear of the patient: every link origin before the scope's x_i that is within 0.25 m
/// horizontally of the tip is at least 0.1 m above it.
bool clearOfThePatient(const RobotModel& model, const KinematicsData& data, LinkId link_i, LinkId camera) {
  const Eigen::Vector3d tip = data.linkPose(camera).translation();
  for (LinkId link = 0; link < link_i; ++link) {
    const Eigen::Vector3d p = data.linkPose(link).translation();
    if ((p - tip).head<2>().norm() < 0.25 && p.z() < tip.z() + 0.1) return false;
  }
  (void)model;
  return true;
}

std::vector<Eigen::VectorXd> seeds(const RobotModel& model) {
  const int n = model.nq();
  Eigen::VectorXd lower(n), upper(n);
  for (int j = 0; j < n; ++j) {
    // Unbounded (continuous) joints are seeded over one turn.
    lower[j] = std::isfinite(model.positionLower()[j]) ? model.positionLower()[j] : -M_PI;
    upper[j] = std::isfinite(model.positionUpper()[j]) ? model.positionUpper()[j] : M_PI;
  }
  std::vector<Eigen::VectorXd> result{0.5 * (lower + upper)};
  std::mt19937_64 rng(1);  // fixed seed: the start configuration is deterministic
  for (int k = 1; k < 24; ++k) {
    Eigen::VectorXd q(n);
    for (int j = 0; j < n; ++j) {
      // Within ±π of the middle: a full turn covers every revolute angle.
      const double lo = std::max(lower[j], 0.5 * (lower[j] + upper[j]) - M_PI);
      const double hi = std::min(upper[j], 0.5 * (lower[j] + upper[j]) + M_PI);
      q[j] = std::uniform_real_distribution<double>(lo, hi)(rng);
    }
    result.push_back(q);
  }
  return result;
}

}  // namespace

Eigen::VectorXd startConfiguration(const RobotModel& model, const EndoscopeLinks& scope) {
  if (isAuthorsArm(model)) return authorsStartConfiguration();
  const LinkId camera = model.linkId(scope.link_optical);
  const LinkId link_i = model.linkId(scope.link_i);
  KinematicsData data(model);
  const std::vector<Eigen::VectorXd> starts = seeds(model);

  // ψ = 0: optical z = −world z (shaft down), optical −y (image up) = world +x, so optical x = −world y.
  Eigen::Matrix3d R_down;
  R_down.col(0) = -Eigen::Vector3d::UnitY();
  R_down.col(1) = -Eigen::Vector3d::UnitX();
  R_down.col(2) = -Eigen::Vector3d::UnitZ();

  double best_score = -1.0;
  Eigen::VectorXd best;
  Eigen::Matrix<double, 6, Eigen::Dynamic> J(6, model.nq());
  for (int reach_step = 0; reach_step <= 10; ++reach_step) {
    const double reach = 0.30 + 0.05 * reach_step;
    for (int roll_step = 0; roll_step < 4; ++roll_step) {
      Eigen::Isometry3d target = Eigen::Isometry3d::Identity();
      target.translation() = Eigen::Vector3d(reach, 0.0, kStartTipHeight);
      target.linear() = R_down * Eigen::AngleAxisd(roll_step * M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
      for (const Eigen::VectorXd& seed : starts) {
        Eigen::VectorXd q = seed;
        if (!solvePose(model, data, camera, target, q)) continue;
        wrapTowardsZero(model, q);
        if (!insideWithMargin(model, q)) continue;
        forwardKinematics(model, data, q);
        if (!clearOfThePatient(model, data, link_i, camera)) continue;
        linkJacobian(model, data, camera, J);
        const double score = Eigen::JacobiSVD<Eigen::Matrix<double, 6, Eigen::Dynamic>>(J).singularValues()[5];
        if (score > best_score) {
          best_score = score;
          best = q;
        }
      }
    }
  }
  if (best.size() == 0) {
    throw ModelError("startConfiguration: '" + model.robotName() + "' cannot place the " + scope.name +
                     " scope's tip at height " + std::to_string(kStartTipHeight) +
                     " m with the shaft vertical at any horizontal reach in [0.3, 0.8] m within its joint limits");
  }
  return best;
}

}  // namespace pivot::robot
