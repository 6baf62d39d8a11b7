// needs: runtime sim
// The one servo loop on any backend: here the simulator on simulated time. A lab connecting its own arm
// writes a runtime::RobotPort (and CameraPort) for it and passes them instead — the rest is the same.
// Store the view 6 cm into the trocar, look away, and servo back to it; print what the runtime measured.
#include <pivot/robot/endoscope.hpp>
#include <pivot/runtime/runtime.hpp>
#include <pivot/sim/backend.hpp>

#include <cstdio>

int main() {
  using namespace pivot;
  const robot::RobotModel model = robot::loadEndoscopeRobot(robot::defaultUrdfPath(), robot::tiltEndoscope());
  runtime::BackendFactory factory;
  sim::registerBackends(factory);
  runtime::BackendRequest request;
  request.robot = "sim";
  request.model = &model;
  request.urdf_path = robot::defaultUrdfPath();
  runtime::Runtime rt(model, robot::tiltEndoscope(), factory.make(request));
  rt.start();
  rt.runFor(0.05);
  if (!rt.initialiseRcm()) return 1;

  const auto drive = [&rt](int axis, double speed, double seconds) {  // a held key of the GUI
    servo::Vector6d twist = servo::Vector6d::Zero();
    twist[axis] = speed;
    for (double t = 0; t < seconds; t += 0.05) {
      rt.twist(twist);
      rt.runFor(0.05);
    }
    rt.twist(servo::Vector6d::Zero());
    rt.runFor(0.2);
  };
  drive(2, 0.02, 3.0);  // insert 6 cm along the optical axis
  const servo::Response view = rt.capture();
  if (!view) return 1;
  drive(4, 0.08, 1.5);  // look away (ω_y)
  if (!rt.execute(view.vertex)) return 1;
  rt.runWhile([](const runtime::Telemetry& t) { return t.session.state == servo::SessionState::Servoing; }, 20.0);

  const runtime::Telemetry t = rt.telemetry();
  std::printf("servo %s after %.2f s: final MPD %.2f px, RCM deviation %.4f mm, %llu frames analysed, %llu dropped\n",
              servo::toString(t.session.state), t.time_s, t.final_mpd_px.first, 1e3 * t.session.rcm_deviation_m,
              static_cast<unsigned long long>(t.frames_processed), static_cast<unsigned long long>(t.frames_dropped));
  return t.session.state == servo::SessionState::Converged ? 0 : 2;
}
