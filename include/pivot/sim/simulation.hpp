#pragma once
/// @file
/// The simulator (docs/CONVENTIONS.md §layers, sim layer): a MuJoCo 2.2 world built from pivot's one URDF — the
/// LBR Med 7 with the selected Storz scope, its tip light and camera — inside an abdominal phantom with
/// a body-wall trocar, a non-planar organ surface, two laparoscopic instruments and phantom repositioning.
///
/// What the controller sees goes through the servo ports (`robot()`, `endoscopeCamera()`); what only an
/// evaluation may look at is in `groundTruth()`.
///
/// Time: the simulation runs on simulated time. The arm is integrated at the physics rate (1 kHz), the
/// endoscope camera captures at its frame rate (30 Hz): a frame's image shows the world at its capture
/// time, and it is rendered when it is first asked for. Endoscope renders run on the simulation's two camera
/// threads, a pipeline (the GL render of a frame overlaps the optics of the one before) that takes frames in
/// the order asked for (auto exposure sees them in that order), so that the world may advance while a
/// frame's pixels are made (requestEndoscopeFrame, waitEndoscopeFrame).
///
/// @warning Threads: a Simulation is not thread-safe; call it from one thread at a time, except
/// waitEndoscopeFrame, which any thread may call. Rendering makes the simulator's own headless GL context
/// (EGL surfaceless, else OSMesa) current for the duration of each render and releases it afterwards, so
/// renders may come from different threads, never concurrently.

#include <pivot/servo/ports.hpp>
#include <pivot/sim/conditions.hpp>
#include <pivot/vision/camera_model.hpp>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <array>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace pivot::sim {

/// Thrown when the simulation cannot be built (bad URDF, MuJoCo compile error, no GL context).
class SimError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The endoscope camera as a calibration would give it: the plumb_bob model of the raw frame
/// (docs/method.md §cameras, scaled to the rendered size) and where the scope's field of view sits in it.
/// Give K and D to the vision layer to undistort; the FOV circle is ground truth for its detector.
struct EndoscopeCameraModel {
  cv::Size image_size;               ///< raw frame size (px)
  cv::Matx33d K;                     ///< camera matrix of the raw frame
  cv::Matx<double, 1, 5> D;          ///< k1, k2, p1, p2, k3 (plumb_bob)
  cv::Point2d fov_centre_px;         ///< centre of the circular field of view in the raw frame
  double fov_radius_px = 0.0;        ///< its radius
};

/// The same calibration as the vision layer's CameraModel (K, D, size of the raw frame): what the servo's
/// Preprocessor undistorts with.
vision::CameraModel toVisionCameraModel(const EndoscopeCameraModel& camera);

struct Options {
  // World.
  std::string urdf_path;             ///< empty: robot::defaultUrdfPath()
  std::string scope = "tilt";        ///< "tilt" (the paper's) or "straight"
  Eigen::VectorXd q_initial;         ///< empty: robot::startConfiguration() (the authors' q0 on the LBR)
  /// The trocar is where the scope tip is at q_initial (λ = 1, docs/method.md §start); the body-wall port and
  /// the phantom are placed around it.
  double physics_rate_hz = 1000.0;
  /// Arm tracking (FRI position mode): first-order lag towards the commanded positions with this time
  /// constant, speed saturated at the URDF velocity limits. 0 = the arm is exactly where commanded.
  double joint_time_constant_s = 0.005;
  /// Nominal period between commands (FRI: 5 ms); a command's joint speed is Δq / max(Δt, this).
  double command_period_s = 0.005;

  // Endoscope camera.
  double camera_rate_hz = 30.0;
  int endoscope_size_px = 480;       ///< raw frame is size × size (the real one is 1000 × 1000)
  bool lens_distortion = true;       ///< apply the calibrated plumb_bob distortion
  /// The scope's calibration (ROS camera_info YAML); empty: models/storz_<scope>_endoscope_camera.yaml.
  std::string camera_info_path;
  /// The scope's field stop in the raw frame, as fractions of its size. (The real tilt scope's circle is
  /// off-centre and clipped by the frame edge, docs/method.md §circle, §real-data; here it sits inside the frame.)
  double fov_centre_x = 0.52, fov_centre_y = 0.50, fov_radius = 0.42;
  /// Ideal-render focal length relative to the raw frame's (1 = no loss at the centre; lower = faster).
  double render_scale = 1.0;
  /// Shade only the part of the ideal render the raw frame reads (the field stop's footprint): faster, and
  /// the frame is the same bit for bit. false renders the whole square (a check, and the overview is never culled).
  bool cull_outside_field_stop = true;
  double vignetting = 0.55;          ///< relative brightness loss at the FOV edge (0 = none)
  double noise_sigma = 2.0;          ///< sensor noise, grey levels (σ of a Gaussian), 0 = none
  std::uint64_t noise_seed = 1;      ///< seeds the sensor noise only
  double light_intensity = 1.0;      ///< scale of the tip light

  // Phantom.
  std::uint64_t texture_seed = 7;    ///< seeds the procedural tissue texture
  int texture_size_px = 1024;        ///< procedural texture resolution (square)
  std::string texture_path;          ///< if set, this image is the tissue texture instead

  // Overview camera (for the GUI).
  int overview_width_px = 640;
  int overview_height_px = 480;

  /// The errors of real hardware and of the patient (conditions.hpp): realistic by default;
  /// loadConditions("ideal") gives the exact world the options above describe alone.
  Conditions conditions;
};

/// Phantom repositioning (paper §clin_protocol_re): the phantom (box, body wall, organs) turns about
/// the vertical line through the trocar and tilts about the horizontal world x axis through the
/// trocar, so the port stays where the scope passes through it.
struct PhantomPose {
  double rotation_rad = 0.0;         ///< about world +z (positive = counter-clockwise seen from above)
  double tilt_rad = 0.0;             ///< about world +x
};

/// An instrument's pose about its own port: it pivots at the port (like the scope at the trocar).
struct InstrumentPose {
  double yaw_rad = 0.0;              ///< about the phantom's vertical, relative to the port's nominal direction
  double pitch_rad = 0.0;            ///< elevation change, relative to the nominal direction
  double insertion_m = 0.0;          ///< tip beyond the port along the shaft; ≤ 0 = withdrawn
  bool operator==(const InstrumentPose&) const = default;
};

/// One point of a scripted instrument path; poses are interpolated linearly in time between them.
struct InstrumentWaypoint {
  double time_s = 0.0;               ///< simulated time
  InstrumentPose pose;
};

/// Everything the evaluation needs and the controller must not see.
struct GroundTruth {
  double time_s = 0.0;
  Eigen::VectorXd q;                       ///< actual joint positions (rad)
  Eigen::Isometry3d T_world_camera;        ///< endoscope optical frame (OpenCV axes), from MuJoCo
  Eigen::Vector3d p_trocar_world;          ///< the port the scope passes through
  Eigen::Vector3d p_rcm_world;             ///< point of the shaft line x_i → x_{i+1} closest to the trocar
  double rcm_deviation_m = 0.0;            ///< ‖p_rcm − p_trocar‖
  double insertion_m = 0.0;                ///< tip depth beyond the trocar along the shaft
  Eigen::Isometry3d T_world_phantom;       ///< the phantom's frame (origin at the trocar at rest)
  /// The frame of the tissue the endoscope sees (the organs): the phantom's frame at rest, displaced by the
  /// organs' breathing (organ_offset_m) instead of the port's. What a returned view is measured against.
  Eigen::Isometry3d T_world_tissue;
  PhantomPose phantom;
  std::array<Eigen::Isometry3d, 2> T_world_instrument_tip;
  std::array<InstrumentPose, 2> instruments;
  // Conditions (all zero in the ideal world).
  Eigen::Vector3d p_port_rest_world;       ///< the port without breathing (the trocar at rest)
  Eigen::Vector3d wall_force_world = Eigen::Vector3d::Zero();  ///< force of the wall on the shaft (N)
  double wall_force_n = 0.0;               ///< its magnitude = wall stiffness × rcm_deviation_m
  double organ_offset_m = 0.0;             ///< organ surface displacement by breathing (along world z)
  Eigen::VectorXd external_torque;         ///< true τ_ext = Jᵀ F of the wall force (N·m), without noise
  Eigen::VectorXd joint_offset_rad;        ///< drawn joint zero offsets: true angle = q + offset
  /// The drawn mount error of the scope on the flange (composed with the URDF's mount origin).
  Eigen::Isometry3d hand_eye_error = Eigen::Isometry3d::Identity();
  bool arm_fault = false;                  ///< the simulated CommandGuard dropped the connection
  std::string arm_fault_reason;
};

/// What the last rendered endoscope frame went through (evaluation and tests).
struct FrameTruth {
  std::uint64_t sequence = 0;
  cv::Point2d motion_blur_px{0, 0};  ///< image motion of the view centre over the exposure
  double exposure_gain = 1.0;        ///< auto-exposure gain applied
  double saturated_fraction = 0.0;   ///< fraction of the field of view at 255 in every channel (highlights)
  /// Wall time of the frame's stages (s), for profiling (bench_sim's BM_EndoscopeFrameStages): the GL render
  /// with its read-back (pixels, and depth when highlights are on), the highlights from the depth (0 without), the optics
  /// (distortion remap, motion blur, vignetting, noise, exposure), and the rest (saturation, auto exposure, JPEG).
  double render_s = 0.0, highlights_s = 0.0, optics_s = 0.0, finish_s = 0.0;
};

/// Commanded steps that a real arm would refuse or fault on.
struct LimitViolations {
  int position = 0;                  ///< commands outside [lower, upper] (refused)
  int velocity = 0;                  ///< commands whose step implies a speed above the limit (saturated)
  int rejected = 0;                  ///< commands refused for any reason (size, non-finite, position)
  double max_velocity_ratio = 0.0;   ///< max over commands and joints of |q̇ implied| / q̇_max
  int faults = 0;                    ///< CommandGuard faults (conditions.arm.command_guard)
};

class Simulation {
 public:
  /// Builds the MuJoCo model from the URDF and the scene. No GL is touched until the first render.
  /// @throws SimError or robot::ModelError
  explicit Simulation(const Options& options = {});
  ~Simulation();
  Simulation(const Simulation&) = delete;
  Simulation& operator=(const Simulation&) = delete;

  const Options& options() const;
  double time() const;
  /// Advances the simulated time by @p dt_s (physics steps of 1/physics_rate_hz; rounds to steps).
  void step(double dt_s);
  /// Advances to @p time_s (no-op if already there or beyond).
  void advanceTo(double time_s);

  // ---- what the controller sees (servo ports) ----
  servo::RobotInterface& robot();
  /// The endoscope camera: latestFrame gives the last frame captured at or before time(), rendered
  /// (requestEndoscopeFrame then waitEndoscopeFrame).
  servo::CameraSource& endoscopeCamera();
  /// Starts rendering the last frame captured at or before time() (once per frame) and returns at once:
  /// @p header gets its sequence and capture time, no pixels (sequence 0: nothing captured yet). At most a
  /// few frames are queued; beyond that it waits for the camera.
  /// @throws SimError when the camera failed (e.g. no GL).
  void requestEndoscopeFrame(servo::Frame& header);
  /// Waits for the pixels of a frame from requestEndoscopeFrame and puts them into @p frame.image. Safe
  /// from any thread, concurrently with the world's. false if the frame is no longer kept (32 newer ones
  /// were rendered since). @throws SimError when the camera failed.
  bool waitEndoscopeFrame(servo::Frame& frame);
  /// waitEndoscopeFrame without the wait: false while the pixels are being made; true once the camera is
  /// done with the frame: the pixels in frame.image, or frame.image empty if the frame is lost.
  bool pollEndoscopeFrame(servo::Frame& frame);
  /// A Clock on simulated time whose sleepUntil advances the simulation.
  servo::Clock& clock();
  /// The camera calibration of the raw endoscope frame (K, D scaled to endoscope_size_px, FOV circle).
  const EndoscopeCameraModel& endoscopeCameraModel() const;

  // ---- rendering on demand ----
  /// Renders the endoscope view of the current state (optics applied), BGR 8 bit.
  cv::Mat renderEndoscope();
  /// The endoscope view without optics: the ideal pinhole render MuJoCo produces, BGR.
  cv::Mat renderEndoscopeIdeal();
  /// The overview camera of the arm and phantom (body wall drawn translucent), BGR.
  cv::Mat overviewImage();
  /// overviewImage without the wait: starts rendering the current state on the camera's render thread
  /// (replacing an overview asked for before and not yet taken) and returns at once.
  void requestOverview();
  /// The overview asked for last, once rendered; then taken (false again until the next is made).
  bool pollOverview(cv::Mat& image);
  /// "egl" or "osmesa" once a render happened, else "".
  std::string glBackend() const;

  // ---- scene controls ----
  /// Sets the phantom pose at once.
  void setPhantomPose(const PhantomPose& pose);
  /// Moves the phantom from its current pose to @p target over @p duration_s of simulated time.
  void movePhantomTo(const PhantomPose& target, double duration_s);
  PhantomPose phantomPose() const;
  /// Sets instrument 0 or 1 at once (clears its path).
  void setInstrumentPose(int instrument, const InstrumentPose& pose);
  /// Follows @p path (times in simulated seconds, increasing); holds the last pose after it.
  void setInstrumentPath(int instrument, std::vector<InstrumentWaypoint> path);
  InstrumentPose instrumentPose(int instrument) const;

  // ---- evaluation only ----
  GroundTruth groundTruth() const;
  LimitViolations limitViolations() const;
  void resetLimitViolations();
  /// Set-up only (tools, scenario preparation), never a controller's path: puts the arm at rest at
  /// @p q at once, as if it had been driven there, without a command (so no CommandGuard check).
  /// @throws std::invalid_argument for a wrong size, non-finite values or positions outside the limits.
  void placeArm(const Eigen::VectorXd& q);
  /// The last rendered endoscope frame's effects.
  FrameTruth frameTruth() const;
  /// Reconnects after a CommandGuard fault (as restarting the FRI application would): the arm holds
  /// where it stopped and accepts commands again.
  void clearArmFault();
  /// The tissue texture in use (BGR), e.g. to inspect it.
  const cv::Mat& tissueTexture() const;
  /// The generated MJCF text (for debugging).
  const std::string& mjcf() const;

  // ---- helpers for scenarios and tests (inverse kinematics on the robot model; not the controller) ----
  /// Joint positions that put the camera at @p T_world_camera (damped least squares from @p q_seed).
  /// @throws SimError if it does not converge to 1e-6 m / 1e-6 rad.
  Eigen::VectorXd solveCameraPose(const Eigen::Isometry3d& T_world_camera, const Eigen::VectorXd& q_seed) const;
  /// The scope pivoted about the trocar: start orientation turned by @p pan_rad about the optical y
  /// axis, @p tilt_rad about optical x, @p roll_rad about the optical axis, then inserted
  /// @p insertion_m along it. (0, 0, 0, 0) is q_initial.
  Eigen::VectorXd configurationAboutTrocar(double insertion_m, double pan_rad = 0.0, double tilt_rad = 0.0,
                                           double roll_rad = 0.0) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The procedural tissue texture: multi-scale noise, mucosal folds and branching vessels, deterministic
/// from @p seed. BGR 8 bit, @p size × @p size.
cv::Mat generateTissueTexture(int size, std::uint64_t seed);

}  // namespace pivot::sim
