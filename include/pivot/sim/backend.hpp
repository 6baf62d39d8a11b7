#pragma once
/// @file
/// The simulator as a runtime backend: robot, camera, clock and world ports over one sim::Simulation.
///
/// Two ways to run it, same ports:
///  - simulated time (default): the Clock is the simulation's; sleepUntil() advances the physics, so the
///    runtime's loop runs as fast as the machine allows and gives the same numbers on any machine
///    (`pivot scenario`, tests, benchmarks). Ports are called from one thread at a time.
///  - real time (`realtime`): the simulation runs on its own thread, physics paced to the wall clock, the
///    camera rendered at its rate, the overview for the GUI; the ports are latest-value mailboxes (an
///    FRI-like link), thread-safe; the Clock is the simulation's time, which runs with the wall clock (and
///    waits for the runtime's vision worker when pace_by_vision is set, so a slow machine slows the world
///    rather than growing the image latency).

#include <pivot/runtime/backend_factory.hpp>
#include <pivot/sim/simulation.hpp>

#include <memory>

namespace pivot::sim {

struct BackendOptions {
  Options sim;
  bool realtime = false;
  // Real time only.
  double overview_rate_hz = 10.0;   ///< overview renders for the GUI (0 = none)
  bool pace_by_vision = true;       ///< the world waits for the runtime's vision worker (see file comment)
};

/// Builds the four ports over a new Simulation.
/// @throws SimError, robot::ModelError
runtime::Backends makeBackends(const BackendOptions& options);

/// Registers the robot scheme "sim" (it brings its own camera, clock and world). Request options:
/// "realtime" (0/1), "seed" (sensor noise seed), "scope", "camera_rate_hz", "pace_by_vision" (0/1),
/// "overview_rate_hz"; the request's urdf_path and scope choose the arm.
void registerBackends(runtime::BackendFactory& factory);

/// The request's options as BackendOptions (also what registerBackends uses).
/// @throws runtime::BackendError for a malformed value.
BackendOptions backendOptionsFrom(const runtime::BackendRequest& request);

}  // namespace pivot::sim
