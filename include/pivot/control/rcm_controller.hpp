#pragma once
/// @file
/// The composite-Jacobian RCM task controller (paper eqs. lambda, dx_RCM, task_jac, pid, proj, projection),
/// fixed where the authors' code was wrong (docs/method.md §control-step, §D1–§D11) and made safe for a real
/// arm. Any serial arm of n joints, 6 ≤ n ≤ robot::kMaxJoints: the DOF comes from the RobotModel.
///
/// One call per control period, ruckig-style:
/// @code
///   RcmController controller(model, robot::tiltEndoscope());          // allocates here, once
///   controller.initialise(q_measured, /*lambda0=*/1.0);
///   RcmStepInput in;  RcmStepOutput out;
///   while (running) {
///     in.q = robot.q();  in.task_camera = e_t;  in.p_trocar_world = p_trocar;  in.dt = clock.dt();
///     if (controller.step(in, out) == RcmStatus::Ok) robot.commandPositions(out.q_command);
///     else hold();  // out.status says why; the controller state is unchanged
///   }
/// @endcode
///
/// What one step does (RcmController::step):
///  1. λ feedback: λ = clamp(projection of the trocar onto the shaft, 0, 1) (the paper's formula; the authors'
///     code projected x_RCM, a no-op). With RcmControllerParams::lambda_feedback = false, λ is the integrated state.
///  2. e^p = [P e_t'; x_trocar − x_RCM] (eq. pid, eq. projection).
///  3. Error mode: u = Kp e^p + Ki e^i + Kd e^d, with e^i = clamp(Σ e^p dt) and e^d = (e^p − e^p_prev)/dt over
///     the measured dt, low-pass filtered (time constant derivative_filter_time_constant), 0 on the first step
///     after initialise()/resetTaskState() (no kick). The RCM rows' proportional gain is capped at 1/dt, so a
///     long period never over-corrects the RCM error (Kp_RCM dt > 2 would diverge).
///     Velocity mode: u = [P twist; Kp_RCM e_RCM] — the twist is the desired task velocity; the integral is left
///     untouched and the derivative memory is cleared.
///  4. [q̇; λ̇] = J_cp^# u by damped least squares, J_cp^# = J_cpᵀ (J_cp J_cpᵀ + μ² I)⁻¹ through a Cholesky
///     factorisation of the 7 × 7 J_cp J_cpᵀ + μ² I (the SVD form when μ = 0), J_cp the 7 × (n + 1) composite
///     Jacobian (eq. task_jac); or with rcm_priority the task in the null space of the RCM objective.
///  5. + the rest-configuration objective projected onto the exact null space of J_cp (gain 0 = off). For n = 6
///     J_cp is square and has no null space: the objective then does nothing.
///  6. Limits: [q̇; λ̇] scaled uniformly by s ∈ [0, 1] so that no |q̇_j| exceeds its velocity limit and no joint
///     crosses [lower + margin, upper − margin] within the step; λ_next clamped to [0, 1].
///  7. Feasibility: the predicted RCM error ‖x_trocar − x_RCM(q + Δq, λ_next)‖ must be ≤ the bound.
///  8. Only then is the state (λ, integral, previous error) committed. A refused step changes nothing.

#include <pivot/control/homography_task.hpp>
#include <pivot/control/rcm_jacobian.hpp>
#include <pivot/control/svd.hpp>
#include <pivot/robot/endoscope.hpp>
#include <pivot/robot/kinematics.hpp>

#include <Eigen/Cholesky>

#include <optional>
#include <string>

namespace pivot::control {

/// What the task input of a step means.
enum class RcmMode {
  Error,     ///< task_camera is the homography task error e_t' (eq. dc, dimensionless): PID of eq. (pid)
  Velocity,  ///< task_camera is the desired camera twist [v (m/s); ω (rad/s)], camera frame (teleoperation)
};
const char* toString(RcmMode mode);

enum class RcmStatus {
  Ok = 0,             ///< step accepted; RcmStepOutput::q_command is the next command
  NotInitialised,     ///< initialise() has not been called
  WrongJointCount,    ///< q does not have the model's n entries
  NonFiniteInput,     ///< q, task_camera or p_trocar_world contains NaN/Inf
  InvalidTimeStep,    ///< dt not in (0, max_dt]
  KinematicsFailure,  ///< forward kinematics or a Jacobian failed
  TaskErrorTooLarge,  ///< ‖P task_camera‖ above max_task_error (Error) or max_task_velocity (Velocity)
  RcmErrorTooLarge,   ///< predicted RCM error after the step above max_predicted_rcm_error
  NumericalFailure,   ///< the solution is not finite
};
const char* toString(RcmStatus status);

/// Bit flags of RcmStepOutput::limits: which limits shaped the step.
enum RcmLimit : unsigned {
  kLimitNone = 0,
  kLimitVelocity = 1u << 0,  ///< q̇ was scaled down to the joint velocity limits
  kLimitPosition = 1u << 1,  ///< q̇ was scaled down to keep the joints inside the position margin
  kLimitLambda = 1u << 2,    ///< λ (now or next) was clamped to [0, 1]
};

/// Every parameter of the controller, SI units. Gains are diagonal; element k of Kp/Ki/Kd acts on row k of
/// e^p = [P e_t' (4 rows, in the order of Projection); e_RCM (x, y, z, world)] — 7 rows whatever the arm.
struct RcmControllerParams {
  /// K^p (eq. pid). Task rows: 1/s per unit of task error (camera velocity = Kp · e, m/s or rad/s);
  /// RCM rows: 1/s. Default: the paper's Kp = diag(1.2, 1.5, 1.5, 1.8, 1e2, 1e2, 1e2) (for P_b).
  Vector7d Kp = (Vector7d() << 1.2, 1.5, 1.5, 1.8, 1e2, 1e2, 1e2).finished();
  /// K^i (eq. pid), 1/s², on e^i = ∫ e^p dt. Default: the paper's diag(3e-3, 2.5e-3, 2.5e-3, 1.5e-3, 0, 0, 0).
  /// (The authors summed e^p per step without dt, docs/method.md; here the integral is scaled by dt.)
  Vector7d Ki = (Vector7d() << 3e-3, 2.5e-3, 2.5e-3, 1.5e-3, 0.0, 0.0, 0.0).finished();
  /// K^d (eq. pid), dimensionless (s · 1/s), on e^d = de^p/dt. Default: the paper's
  /// diag(6e-2, 5e-2, 5e-2, 3e-2, 0, 0, 0).
  Vector7d Kd = (Vector7d() << 6e-2, 5e-2, 5e-2, 3e-2, 0.0, 0.0, 0.0).finished();
  /// Time constant τ_d (s) of the first-order low-pass on e^d; 0 = the raw backward difference.
  /// Default 0.03 s, about the authors' controller period (~33 Hz, docs/method.md) over which their
  /// derivative acted. Why filter: with a position-controlled arm the error responds within the step, so the
  /// raw difference is unstable whenever g · Kd > 1, g the loop gain of a row (1/s) — e.g. P_a with a scene
  /// 10 cm away (g ≈ 1/d + 1/ℓ ≈ 20/s, Kd = 0.05–0.06) oscillates at any rate; filtering scales that product
  /// by dt/(τ_d + dt).
  double derivative_filter_time_constant = 0.03;
  /// Anti-wind-up: each component of e^i is clamped to ±integral_limit (task-error units · s, m · s for RCM).
  Vector7d integral_limit = Vector7d::Constant(1.0);
  /// μ, damping of the damped least squares (units of the singular values of J_cp). Paper: 5e-4.
  double damping = 5e-4;
  /// eq. (projection): P_b (paper default) or P_a.
  Projection projection = Projection::Pb;
  /// false: J_cp^# of eq. (pid) (the paper's). true: RCM first, the task in the null space of J_RCM.
  bool rcm_priority = false;
  /// true: λ from the trocar every step (the paper); false: λ integrated open loop from λ0 (Aghakhani et al.).
  bool lambda_feedback = true;
  /// Gain k_rest (1/s) of the secondary objective q̇ = k_rest (q_rest − q), projected onto the null space of
  /// J_cp (the paper's future work: joints that return to their start). 0 = off. No effect for n = 6.
  double nullspace_gain = 0.0;
  /// Rest configuration (rad, n entries) for the null-space objective; unset = the q given to initialise().
  std::optional<robot::JointVector> q_rest;
  /// Joints are kept inside [lower + margin, upper − margin] (rad).
  double joint_position_margin = 0.05;
  /// Joint velocities are kept within this fraction of the URDF velocity limits, (0, 1].
  double velocity_limit_fraction = 1.0;
  /// A step whose predicted RCM error exceeds this bound (m) is refused. Default 10 mm (the authors' t1_p_trocar).
  double max_predicted_rcm_error = 0.01;
  /// Error mode: a step with ‖P e_t'‖₂ above this bound (dimensionless) is refused.
  double max_task_error = 1.0;
  /// Velocity mode: a step with ‖P twist‖₂ above this bound (m/s and rad/s mixed) is refused.
  double max_task_velocity = 1.0;
  /// Steps with dt > max_dt (s) are refused (a stalled loop must not turn into one large jump).
  double max_dt = 0.1;

  /// Empty when every parameter is valid, else a message naming the first one at fault. Checks that do not
  /// depend on the arm; RcmController also checks q_rest against the arm's joint count.
  std::string validate() const;
};

/// Input of one control step.
struct RcmStepInput {
  robot::JointVector q;                      ///< measured joint positions (rad), n entries
  Vector6d task_camera = Vector6d::Zero();   ///< e_t' = [e_v; e_ω] (Error) or twist [v; ω] (Velocity), camera frame
  Eigen::Vector3d p_trocar_world = Eigen::Vector3d::Zero();  ///< x_trocar (m, world)
  double dt = 0.005;                         ///< measured control period (s); Δq = dt q̇
  RcmMode mode = RcmMode::Error;
};

/// Output of one control step (joint vectors have the input's n entries). On a refused step: status says why,
/// qd/dq/lambda_dot/velocity_scale are 0, q_command = q, and the diagnostic fields computed before the refusal
/// are filled (the rest are 0).
struct RcmStepOutput {
  RcmStatus status = RcmStatus::NotInitialised;
  robot::JointVector qd;                  ///< q̇ after limits (rad/s)
  robot::JointVector dq;                  ///< Δq = dt q̇ (rad)
  robot::JointVector q_command;           ///< q + Δq (rad): the next position command
  double lambda = 0.0;                    ///< λ used in this step, in [0, 1]
  double lambda_dot = 0.0;                ///< λ̇ after limits (1/s)
  double lambda_next = 0.0;               ///< λ after the step, clamped to [0, 1]
  Eigen::Vector3d p_rcm_world = Eigen::Vector3d::Zero();  ///< x_RCM(q, λ), eq. (lambda)
  double rcm_error = 0.0;                 ///< ‖x_trocar − x_RCM(q, λ)‖ (m)
  double rcm_error_predicted = 0.0;       ///< ‖x_trocar − x_RCM(q + Δq, λ_next)‖ (m)
  Vector7d error = Vector7d::Zero();      ///< e^p = [P task_camera; e_RCM]
  double velocity_scale = 1.0;            ///< s ∈ [0, 1] applied uniformly to [q̇; λ̇]
  unsigned limits = kLimitNone;           ///< RcmLimit flags
};

/// The RCM task controller. Not thread-safe; one instance per arm.
class RcmController {
 public:
  /// Preallocates every workspace. @p model must outlive the controller.
  /// @throws std::invalid_argument if the model has fewer than 6 joints (4 task + 3 RCM rows need n + 1 ≥ 7
  ///         unknowns), a link of @p scope is not on the chain, or @p params is invalid (the message says which).
  RcmController(const robot::RobotModel& model, const robot::EndoscopeLinks& scope,
                const RcmControllerParams& params = {});

  /// Sets λ = clamp(@p lambda0, 0, 1), takes @p q as the rest configuration unless params.q_rest is set, and
  /// clears the task state. Must be called before the first step(). Never allocates.
  /// @return false (and changes nothing) if @p q does not have n finite entries or λ0 is NaN.
  bool initialise(const Eigen::Ref<const Eigen::VectorXd>& q, double lambda0);

  /// Clears the integral and derivative memory (call on a new goal or target vertex). Keeps λ.
  void resetTaskState();

  /// One control step; see the file comment. Never allocates, never throws.
  /// @param[out] out  always written
  RcmStatus step(const RcmStepInput& in, RcmStepOutput& out);

  /// Replaces the parameters (not real-time: validates). Returns params.validate(); on error nothing changes.
  /// The task state is reset when the projection changes (the rows of e^p change meaning).
  std::string setParams(const RcmControllerParams& params);

  const RcmControllerParams& params() const { return params_; }
  /// n, the arm's number of joints.
  int numJoints() const { return n_; }
  /// σ_min(J_cp) of the last step that reached the solve (0 before): a distance to singularity. A diagnostic,
  /// computed on demand (an SVD of J_cp; not real-time critical, but allocation-free).
  double minSingularValue() const;
  bool initialised() const { return initialised_; }
  /// λ state: the value after the last accepted step (or λ0).
  double lambda() const { return lambda_; }
  /// e^i = ∫ e^p dt (clamped).
  const Vector7d& integral() const { return integral_; }
  /// e^p of the last accepted Error step; meaningful only when hasPreviousError().
  const Vector7d& previousError() const { return previous_error_; }
  /// The filtered e^d of the last accepted Error step (0 after a reset).
  const Vector7d& derivative() const { return derivative_; }
  bool hasPreviousError() const { return has_previous_error_; }
  const robot::JointVector& restConfiguration() const { return q_rest_; }

 private:
  std::string checkArmParams(const RcmControllerParams& params) const;
  void solve(const Vector7d& u, UnknownVector& x);
  void solveRcmPriority(const Vector7d& u, UnknownVector& x);
  void addNullSpaceObjective(const robot::JointVector& q, UnknownVector& x);

  const robot::RobotModel* model_;
  int n_;
  robot::LinkId link_i_, link_optical_;
  RcmControllerParams params_;
  robot::JointVector q_lower_, q_upper_, qd_max_;

  // State (changed only by an accepted step, initialise, resetTaskState, setParams).
  bool initialised_ = false;
  double lambda_ = 1.0;
  Vector7d integral_ = Vector7d::Zero();
  Vector7d previous_error_ = Vector7d::Zero();
  Vector7d derivative_ = Vector7d::Zero();
  bool has_previous_error_ = false;
  robot::JointVector q_rest_;

  // Workspace.
  robot::KinematicsData data_;
  LinkJacobian J_i_, J_ip1_;
  RcmJacobian J_rcm_;
  CompositeJacobian J_cp_;
  bool have_J_cp_ = false;
  Eigen::LLT<Eigen::Matrix<double, 7, 7>> llt_cp_;
  Eigen::LLT<Eigen::Matrix<double, 3, 3>> llt_rcm_;
  Eigen::LLT<Eigen::Matrix<double, 4, 4>> llt_task_;
  // μ = 0 only: the SVD form (the pseudo-inverse skips exactly-zero singular values, a Cholesky cannot).
  Eigen::JacobiSVD<CompositeJacobian> svd_cp_;
  Eigen::JacobiSVD<RcmJacobian> svd_rcm_;
  Eigen::JacobiSVD<ProjectedTaskJacobian> svd_task_;
};

}  // namespace pivot::control
