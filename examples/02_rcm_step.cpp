// needs: robot control
// One step of the RCM visual-servo controller at the authors' start pose: the trocar at the camera (λ = 1),
// a task error of v_z = 0.1 (advance along the optical axis), paper gains — the reference step.
#include <pivot/control/rcm_controller.hpp>

#include <iostream>

int main() {
  using namespace pivot;
  const robot::RobotModel model = robot::loadEndoscopeRobot(robot::defaultUrdfPath(), robot::tiltEndoscope());
  robot::KinematicsData data(model);
  const robot::JointVector q0 = robot::authorsStartConfiguration();
  robot::forwardKinematics(model, data, q0);

  control::RcmControllerParams params;  // the paper's Kp; Ki = Kd = 0 for the reference step
  params.Ki.setZero();
  params.Kd.setZero();
  control::RcmController controller(model, robot::tiltEndoscope(), params);  // allocates here, once
  controller.initialise(q0, /*lambda0=*/1.0);

  control::RcmStepInput in;
  in.q = q0;
  in.task_camera << 0.0, 0.0, 0.1, 0.0, 0.0, 0.0;  // e_t' = [e_v; e_ω], camera frame
  in.p_trocar_world = data.linkPose(model.linkId(robot::tiltEndoscope().link_optical)).translation();
  in.dt = 0.01;
  control::RcmStepOutput out;
  if (controller.step(in, out) != control::RcmStatus::Ok) {
    std::cerr << "refused: " << control::toString(out.status) << "\n";
    return 1;
  }
  std::cout << "dq      = " << out.dq.transpose() << " rad\n"
            << "dlambda = " << out.lambda_next - out.lambda << "\n"
            << "predicted RCM error " << out.rcm_error_predicted * 1e3 << " mm\n";
}
