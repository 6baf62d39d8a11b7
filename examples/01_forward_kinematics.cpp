// needs: robot
// The endoscope camera pose at the authors' start configuration, and the RCM line x_i → x_{i+1}.
#include <pivot/robot/endoscope.hpp>
#include <pivot/robot/kinematics.hpp>

#include <iostream>

int main() {
  using namespace pivot::robot;
  const EndoscopeLinks scope = tiltEndoscope();
  const RobotModel model = loadEndoscopeRobot(defaultUrdfPath(), scope);  // immutable, built once
  KinematicsData data(model);                                            // preallocated workspace

  if (forwardKinematics(model, data, authorsStartConfiguration()) != KinematicsStatus::Ok) return 1;
  const Eigen::Vector3d p_ip1 = data.linkPose(model.linkId(scope.link_optical)).translation();
  const Eigen::Vector3d p_i = data.linkPose(model.linkId(scope.link_i)).translation();

  Eigen::Matrix<double, 6, 7> J_camera;
  linkJacobian(model, data, model.linkId(scope.link_optical), J_camera);  // rows [v; ω], world frame

  std::cout << "camera x_{i+1} = " << p_ip1.transpose() << " m\n"
            << "x_i            = " << p_i.transpose() << " m\n"
            << "shaft length   = " << (p_ip1 - p_i).norm() << " m\n"
            << "camera Jacobian (world, [v; w]):\n" << J_camera << "\n";
}
