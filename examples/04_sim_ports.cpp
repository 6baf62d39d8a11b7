// needs: sim
// The simulator through the servo ports: insert the scope 6 cm at 200 Hz (FRI-like), read the 30 Hz
// endoscope frames, then compare what the controller sees with the ground truth.
#include <pivot/sim/simulation.hpp>

#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cstdio>

int main() {
  pivot::sim::Simulation sim;  // tilt scope at the authors' q0, noise seed 1, texture seed 7
  pivot::servo::RobotInterface& arm = sim.robot();
  pivot::servo::CameraSource& camera = sim.endoscopeCamera();

  const Eigen::VectorXd q_start = arm.readJointState().position;
  const Eigen::VectorXd q_goal = sim.configurationAboutTrocar(0.06);  // helper IK, evaluation side
  pivot::servo::Frame frame;
  for (int k = 1; k <= 400; ++k) {  // 2 s at 5 ms
    const double s = std::min(1.0, k / 300.0);
    arm.commandJointPositions(q_start + s * (q_goal - q_start));
    sim.clock().sleepUntil(0.005 * k);
    camera.latestFrame(frame);  // renders only when a new 30 Hz frame was captured
  }
  cv::imwrite("sim_endoscope.png", frame.image);

  const pivot::sim::GroundTruth truth = sim.groundTruth();
  std::printf("frame %llu at t = %.3f s, %dx%d\n", static_cast<unsigned long long>(frame.sequence), frame.time_s,
              frame.image.cols, frame.image.rows);
  std::printf("insertion %.1f mm, RCM deviation %.3f mm, velocity-limit violations %d\n", truth.insertion_m * 1e3,
              truth.rcm_deviation_m * 1e3, sim.limitViolations().velocity);
  return 0;
}
