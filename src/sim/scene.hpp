#pragma once
// The MJCF text of the simulated world: the arm and the selected scope generated from pivot's URDF
// (one source of truth), the endoscope camera and tip light at the optical frame, and the abdominal
// phantom laid out around the trocar.

#include <pivot/robot/endoscope.hpp>

#include <Eigen/Geometry>

#include <array>
#include <functional>
#include <string>
#include <vector>

namespace pivot::sim::detail {

struct SceneSpec {
  std::string urdf_path;
  robot::EndoscopeLinks scope;
  Eigen::Vector3d p_trocar_world;     ///< scope tip at q_initial
  Eigen::Vector3d scope_axis_world;   ///< optical z at q_initial (unit), into the body
  double endoscope_fovy_deg = 60.0;   ///< of the ideal pinhole render
  int offscreen_width = 640, offscreen_height = 480;
  int texture_size = 1024;
  double light_intensity = 1.0;
  int overview_width = 640, overview_height = 480;
  /// The field-stop mask (Options::cull_outside_field_stop): the inner edge of a black ring in the optical
  /// frame at depth kFieldStopMaskDepth, as normalised rays (x right, y down); the ring reaches out to the
  /// slope field_stop_mask_outer. Empty: no mask.
  std::vector<Eigen::Vector2d> field_stop_mask_hole;
  double field_stop_mask_outer = 2.0;
  /// The true arm's kinematic errors: called once per emitted joint of the arm, root to tip, with the
  /// joint's name and its URDF origin; returns the error, in the parent frame (error ∘ origin).
  /// @p hand_eye is true for the scope's mount on the flange. Empty: the URDF exactly.
  std::function<Eigen::Isometry3d(const std::string& joint, const Eigen::Vector3d& origin, bool hand_eye)> origin_error;
};

/// Geometry the simulation needs besides the MJCF.
struct SceneLayout {
  double heading_rad = 0.0;                         ///< yaw of the phantom frame at rest
  std::array<Eigen::Vector3d, 2> port_phantom;       ///< instrument ports in the phantom frame
  std::array<Eigen::Vector3d, 2> instrument_axis_phantom;  ///< nominal instrument directions (unit)
  double instrument_length = 0.36;                  ///< shaft length (m)
};

/// Geom groups: what each camera draws.
inline constexpr int kGroupCommon = 0;
inline constexpr int kGroupRobot = 1;
inline constexpr int kGroupEndoscopeOnly = 2;   // inner face of the body wall (opaque)
inline constexpr int kGroupOverviewOnly = 3;    // phantom shell, translucent body wall
inline constexpr int kGroupFieldStopMask = 4;   // the endoscope render's mask (drawn first when culling)
/// Depth of the field-stop mask in front of the camera (m): beyond the near plane (2 mm), nearer than tissue.
inline constexpr double kFieldStopMaskDepth = 0.005;

/// @throws SimError or robot::ModelError
std::string buildMjcf(const SceneSpec& spec, SceneLayout& layout);

}  // namespace pivot::sim::detail
