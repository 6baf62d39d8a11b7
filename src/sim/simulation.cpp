#include <pivot/sim/simulation.hpp>

#include "gl_context.hpp"
#include "optics.hpp"
#include "scene.hpp"
#include "smoothing.hpp"

#include <pivot/robot/endoscope.hpp>
#include <pivot/robot/kinematics.hpp>

#include <mujoco/mujoco.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <deque>
#include <condition_variable>
#include <exception>
#include <limits>
#include <mutex>
#include <numbers>
#include <random>
#include <thread>

namespace pivot::sim {
namespace {

// MuJoCo's own handlers write MUJOCO_LOG.TXT into the working directory, and its error handler prints
// "Press Enter to exit" and waits on stdin. pivot's: a warning goes to the log (stderr), an error becomes
// a SimError (issue 14).
void onMujocoWarning(const char* message) { std::fprintf(stderr, "pivot sim: MuJoCo warning: %s\n", message); }
[[noreturn]] void onMujocoError(const char* message) { throw SimError(std::string("MuJoCo error: ") + message); }
void installMujocoHandlers() {
  static std::once_flag once;
  std::call_once(once, [] {
    mju_user_warning = onMujocoWarning;
    mju_user_error = onMujocoError;
  });
}

constexpr int kInstruments = 2;

/// The raw-frame camera model: the scope's calibration (models/storz_<scope>_endoscope_camera.yaml, the
/// authors' ost.yaml, docs/method.md §cameras) scaled from its size to endoscope_size_px (pixel centres:
/// x' = (x + 0.5) s − 0.5).
EndoscopeCameraModel makeCameraModel(const Options& o) {
  const std::string path = o.camera_info_path.empty()
                               ? robot::modelsDirectory() + "/storz_" + o.scope + "_endoscope_camera.yaml"
                               : o.camera_info_path;
  vision::CameraModel calibration;
  try {
    calibration = vision::loadCameraInfo(path);
  } catch (const vision::CameraInfoError& e) {
    throw SimError(std::string("endoscope calibration: ") + e.what());
  }
  if (calibration.width != calibration.height) throw SimError("endoscope calibration '" + path + "' is not square");
  const int N = o.endoscope_size_px;
  if (N < 64) throw SimError("endoscope_size_px must be at least 64");
  const double s = N / static_cast<double>(calibration.width);
  const Eigen::Matrix3d& K = calibration.K;
  EndoscopeCameraModel cam;
  cam.image_size = {N, N};
  cam.K = cv::Matx33d(K(0, 0) * s, 0, (K(0, 2) + 0.5) * s - 0.5, 0, K(1, 1) * s, (K(1, 2) + 0.5) * s - 0.5, 0, 0, 1);
  cam.D = cv::Matx<double, 1, 5>::zeros();
  if (o.lens_distortion) {
    for (int k = 0; k < 5; ++k) cam.D(0, k) = calibration.D[k];
  }
  // Conditions: the sensor clips the circle as on the real tilt scope (scale 1, shift 0: inside the frame).
  cam.fov_centre_px = {(o.fov_centre_x + o.conditions.image.fov_centre_shift_x) * N, o.fov_centre_y * N};
  cam.fov_radius_px = o.fov_radius * o.conditions.image.fov_radius_scale * N;
  return cam;
}

double smoothstep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3 - 2 * x);
}

InstrumentPose lerp(const InstrumentPose& a, const InstrumentPose& b, double t) {
  return {a.yaw_rad + t * (b.yaw_rad - a.yaw_rad), a.pitch_rad + t * (b.pitch_rad - a.pitch_rad),
          a.insertion_m + t * (b.insertion_m - a.insertion_m)};
}

// π about x: MuJoCo camera axes (y up, looking along −z) ↔ the OpenCV optical frame.
const Eigen::Matrix3d kMujocoToOptical = Eigen::Vector3d(1, -1, -1).asDiagonal();

// The highlights (Impl::highlights) work at a quarter of the render's resolution and smooth the depth there.
constexpr int kHighlightReduce = 4;
constexpr double kHighlightDepthSigma = 1.5;  // small pixels
/// The render pixels a frame reads, grown by this (render pixels): what the field-stop mask leaves shaded, and
/// all the highlights read (they weight every render pixel by whether it lies there).
constexpr double kFootprintMarginPx = 1.0;

}  // namespace

struct Simulation::Impl {
  // ---------------------------------------------------------------- state
  struct WorldState {
    Eigen::VectorXd q;
    PhantomPose phantom;
    std::array<InstrumentPose, kInstruments> instruments;
    double breath = 0.0;  ///< ventilation phase: sin(2π f t + φ), scales the port and organ displacements
  };
  /// The shaft against the abdominal wall (true kinematics).
  struct Wall {
    Eigen::Vector3d p_i, p_tip, axis, p_port, p_rcm, force;
    double insertion = 0.0, deviation = 0.0;
    bool contact = false;
  };

  Options options;
  robot::EndoscopeLinks scope;
  robot::RobotModel model;
  mutable robot::KinematicsData kinematics;
  robot::LinkId optical_link = 0, shaft_link = 0;
  EndoscopeCameraModel camera_model;
  detail::Optics optics;
  detail::SceneLayout layout;
  std::string mjcf;
  cv::Mat texture;

  mjModel* m = nullptr;
  mjData* d = nullptr;
  std::vector<int> qpos_address;  // per robot joint
  std::vector<int> dof_address;   // per robot joint
  int organs_mocap = -1;
  int phantom_mocap = -1;
  std::array<int, kInstruments> instrument_mocap{-1, -1};
  int endoscope_camera = -1, overview_camera = -1;
  std::vector<int> room_lights;
  int scope_light = -1;
  int field_stop_mask_geom = -1;  // -1: no mask (Options::cull_outside_field_stop false)
  /// The highlights' weights (with highlights only): 1 on the render pixels inside the footprint grown by
  /// kFootprintMarginPx, 0 elsewhere (rows bottom-up, CV_32F); its area average at the highlights' resolution;
  /// and that smoothed as the depth is. Fixed by the optics.
  cv::Mat highlight_weight, highlight_weight_small;
  detail::EdgeAwareSmoother highlight_smoother;  ///< the depth's smoothing, with highlight_weight_small
  int shaft_body = -1, optical_body = -1;

  // GL, created on the first render.
  std::unique_ptr<detail::GlContext> gl;
  mjvScene scene{};
  mjvOption vis_options{};
  mjrContext render_context{};
  bool gl_ready = false;
  std::mutex render_mutex;
  std::mutex gl_name_mutex;
  std::string gl_name;  // the GL backend, once made (glBackend())

  // Time and arm.
  std::int64_t steps = 0;
  double dt = 0.001;
  Eigen::Isometry3d T_world_camera0 = Eigen::Isometry3d::Identity();
  Eigen::Vector3d p_trocar = Eigen::Vector3d::Zero();
  Eigen::VectorXd q, qd, q_target, q_lower, q_upper, qd_max;
  bool has_command = false;
  double last_command_time = 0.0;
  LimitViolations violations;

  // Conditions: the true arm, its FRI response and sensors, the patient.
  Conditions cond;
  Eigen::VectorXd joint_offset;                       // true joint angle = q + joint_offset
  Eigen::Isometry3d hand_eye_error = Eigen::Isometry3d::Identity();
  Eigen::VectorXd q_ref;                              // what the joint servo tracks (commands after the dead time)
  struct PendingCommand {
    double time = 0.0;
    Eigen::VectorXd q;
  };
  std::deque<PendingCommand> pending;
  std::int64_t steps_per_measurement = 0;             // 0: a measurement every physics step (exact world)
  servo::JointState measured;
  Eigen::VectorXd q_measured_previous;
  bool has_measurement = false;
  std::mt19937_64 sensor_rng;
  std::normal_distribution<double> gaussian{0.0, 1.0};
  bool faulted = false;
  std::string fault_reason;
  Eigen::Vector3d p_port_rest = Eigen::Vector3d::Zero();

  // Phantom motion.
  PhantomPose phantom, phantom_from, phantom_to;
  double phantom_move_start = 0.0, phantom_move_duration = 0.0;
  bool phantom_moving = false;

  // Instruments.
  std::array<InstrumentPose, kInstruments> instruments{};
  std::array<std::vector<InstrumentWaypoint>, kInstruments> paths;

  // Camera frames: a snapshot of the world at each capture, rendered when first asked for.
  std::int64_t camera_tick = -1;
  WorldState capture_state;
  double capture_time = 0.0;
  std::int64_t capture_step = 0;
  std::uint64_t capture_sequence = 0;
  // Exposure: the state when the next frame's exposure began (for motion blur).
  WorldState exposure_start_state, capture_exposure_state;
  bool has_exposure_start = false, capture_has_exposure_start = false;
  std::uint64_t requested_sequence = 0;  // the newest frame handed to the camera

  // The camera (requestFrame … renderLoop, opticsLoop): two threads in a pipeline, the GL render of a frame
  // overlapping the optics of the one before; the jobs, the frames made, the render's mjData, the AE.
  enum class JobKind {
    Frame,     // a captured frame (requestFrame): kept for waitFrame
    OneOff,    // renderEndoscope() of the current state (renderNow)
    Overview,  // the overview camera, no optics (requestOverview)
  };
  struct CameraJob {
    JobKind kind = JobKind::Frame;
    std::uint64_t id = 0;
    WorldState state, exposure_start;
    bool has_exposure_start = false;
    std::int64_t step = 0;        // the frame's physics step: its sensor noise
    std::uint64_t sequence = 0;   // the frame's (Frame jobs)
    double time_s = 0.0;
  };
  struct RawFrame {
    CameraJob job;
    cv::Mat rgb, depth;             // bottom-up, as GL gives them
    cv::Point2d blur_px{0.0, 0.0};  // image motion over the exposure
    double render_s = 0.0;
  };
  struct CameraResult {
    std::uint64_t sequence = 0;
    double time_s = 0.0;
    cv::Mat image;
  };
  /// Frames kept for waitFrame: more than the runtime keeps in flight (runtime::kMaxVisionPipelineDepth),
  /// with the frames it drops, which are rendered all the same.
  static constexpr std::size_t kKeptFrames = 32;
  static constexpr std::size_t kMaxQueuedFrames = 4;
  std::mutex camera_mutex;
  std::condition_variable camera_changed;
  std::deque<CameraJob> camera_jobs;
  std::deque<RawFrame> raw_frames;  // rendered, waiting for the optics
  std::deque<CameraResult> camera_results;
  std::uint64_t submitted_job = 0, completed_job = 0, submitted_sequence = 0, completed_sequence = 0;
  cv::Mat oneoff_image;
  std::uint64_t overview_job = 0;  // the last overview asked for (requestOverview), 0: none
  cv::Mat overview_image;          // its pixels once made (BGR, top-down)
  bool overview_done = false;
  FrameTruth frame_truth;  // of the last render
  std::exception_ptr camera_failure;
  bool camera_stopping = false;
  std::thread render_thread, optics_thread;
  mjData* camera_d = nullptr;  // the render thread's
  double ae_gain = 1.0;        // the optics thread's

  // Ports.
  struct RobotPort final : servo::RobotInterface {
    Impl* impl;
    explicit RobotPort(Impl* i) : impl(i) {}
    servo::JointState readJointState() override { return impl->readJointState(); }
    bool commandJointPositions(const Eigen::Ref<const Eigen::VectorXd>& q_command) override { return impl->command(q_command); }
    int numJoints() const override { return impl->model.nq(); }
  } robot_port{this};
  struct CameraPort final : servo::CameraSource {
    Impl* impl;
    explicit CameraPort(Impl* i) : impl(i) {}
    bool latestFrame(servo::Frame& frame) override { return impl->latestFrame(frame); }
    std::string name() const override { return "sim/" + impl->scope.name + "_endoscope"; }
  } camera_port{this};
  struct ClockPort final : servo::Clock {
    Impl* impl;
    explicit ClockPort(Impl* i) : impl(i) {}
    double now() const override { return impl->time(); }
    void sleepUntil(double time_s) override { impl->advanceTo(time_s); }
  } clock_port{this};

  static robot::RobotModel loadModel(const Options& o) {
    const std::string urdf = o.urdf_path.empty() ? robot::defaultUrdfPath() : o.urdf_path;
    return robot::loadEndoscopeRobot(urdf, robot::endoscopeByName(o.scope));
  }
  static detail::OpticsConfig opticsConfig(const Options& o) {
    detail::OpticsConfig c;
    c.camera = makeCameraModel(o);
    c.lens_distortion = o.lens_distortion;
    c.vignetting = o.vignetting;
    c.noise_sigma = o.noise_sigma;
    c.noise_seed = o.noise_seed;
    c.render_scale = o.render_scale;
    return c;
  }
  /// Draws the true arm's kinematic errors (seeded by the conditions): called by the scene builder for
  /// every joint origin of the arm, root to tip, in a fixed order.
  Eigen::Isometry3d drawOriginError(std::mt19937_64& rng, const Eigen::Vector3d& origin, bool hand_eye) {
    std::normal_distribution<double> n(0.0, 1.0);
    Eigen::Isometry3d e = Eigen::Isometry3d::Identity();
    const ArmConditions& a = cond.arm;
    if (hand_eye) {
      const Eigen::Vector3d t(n(rng), n(rng), n(rng));
      const Eigen::Vector3d r(n(rng), n(rng), n(rng));
      e.translation() = a.hand_eye_translation_sigma_m * t;
      const Eigen::Vector3d w = a.hand_eye_rotation_sigma_rad * r;
      if (w.norm() > 0) e.linear() = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
      hand_eye_error = e;
    } else if (origin.norm() > 1e-9) {
      e.translation() = a.link_length_sigma_m * n(rng) * origin.normalized();  // the link is longer or shorter
    }
    return e;
  }

  explicit Impl(const Options& o)
      : options(o),
        scope(robot::endoscopeByName(o.scope)),
        model(loadModel(o)),
        kinematics(model),
        camera_model(makeCameraModel(o)),
        optics(opticsConfig(o)),
        cond(o.conditions),
        sensor_rng(detail::splitmix64(o.conditions.seed ^ 0x5e4503ULL)) {
    if (options.urdf_path.empty()) options.urdf_path = robot::defaultUrdfPath();
    if (options.q_initial.size() == 0) options.q_initial = robot::startConfiguration(model, scope);
    if (options.q_initial.size() != model.nq()) throw SimError("q_initial has the wrong size");
    if (!(options.physics_rate_hz > 0) || !(options.camera_rate_hz > 0)) throw SimError("rates must be positive");
    dt = 1.0 / options.physics_rate_hz;
    optical_link = model.linkId(scope.link_optical);
    shaft_link = model.linkId(scope.link_i);
    q_lower = model.positionLower();
    q_upper = model.positionUpper();
    qd_max = model.velocityLimit();
    q = options.q_initial;
    qd = Eigen::VectorXd::Zero(q.size());
    q_target = q;
    q_ref = q;
    if (cond.arm.measurement_period_s > 0.0) {
      steps_per_measurement = std::max<std::int64_t>(1, std::llround(cond.arm.measurement_period_s / dt));
    }
    // The true arm: seeded draws, joint offsets first, then the origins in the scene builder's order.
    std::mt19937_64 draw(detail::splitmix64(cond.seed));
    std::normal_distribution<double> unit(0.0, 1.0);
    joint_offset = Eigen::VectorXd::Zero(q.size());
    for (Eigen::Index j = 0; j < q.size(); ++j) joint_offset[j] = cond.arm.joint_offset_sigma_rad * unit(draw);

    // The trocar: the scope tip at the start configuration (λ = 1, docs/method.md §start).
    if (robot::forwardKinematics(model, kinematics, q) != robot::KinematicsStatus::Ok) {
      throw SimError("forward kinematics failed at q_initial");
    }
    T_world_camera0 = kinematics.linkPose(optical_link);
    p_trocar = T_world_camera0.translation();

    detail::SceneSpec spec;
    spec.urdf_path = options.urdf_path;
    spec.scope = scope;
    spec.p_trocar_world = p_trocar;
    spec.scope_axis_world = T_world_camera0.linear().col(2);
    spec.endoscope_fovy_deg = optics.renderFovyDeg();
    spec.offscreen_width = std::max(optics.renderSize().width, options.overview_width_px);
    spec.offscreen_height = std::max(optics.renderSize().height, options.overview_height_px);
    spec.texture_size = options.texture_size_px;
    spec.light_intensity = options.light_intensity;
    spec.overview_width = options.overview_width_px;
    spec.overview_height = options.overview_height_px;
    if (options.cull_outside_field_stop) {
      // The render's pixels no frame reads: outside the optics' footprint grown by a pixel. The highlights read
      // only inside it too (highlight_weight).
      for (const cv::Point2d& ray : optics.renderFootprint(kFootprintMarginPx)) spec.field_stop_mask_hole.emplace_back(ray.x, ray.y);
      // Beyond the render's corners: its half side over the focal length, times √2, with room.
      spec.field_stop_mask_outer = 1.5 * std::numbers::sqrt2 * 0.5 * optics.renderSize().width / optics.renderFocalPx();
    }
    const ArmConditions& arm = cond.arm;
    if (arm.link_length_sigma_m > 0 || arm.hand_eye_translation_sigma_m > 0 || arm.hand_eye_rotation_sigma_rad > 0) {
      spec.origin_error = [this, &draw](const std::string&, const Eigen::Vector3d& origin, bool hand_eye) {
        return drawOriginError(draw, origin, hand_eye);
      };
    }
    mjcf = detail::buildMjcf(spec, layout);
    if (cond.image.specular > 0.0) {
      cv::Mat inside;
      cv::flip(optics.renderFootprintMask(kFootprintMarginPx), inside, 0);
      inside.convertTo(highlight_weight, CV_32F, 1.0 / 255.0);
      cv::resize(highlight_weight, highlight_weight_small, highlight_weight.size() / kHighlightReduce, 0, 0, cv::INTER_AREA);
      highlight_smoother = detail::EdgeAwareSmoother(highlight_weight_small, kHighlightDepthSigma);
    }

    loadMujoco();
    loadTexture();
    // The port is where the true scope tip is at the start (it was placed there), not where the
    // controller's model puts it. (Without kinematic errors both agree; the model's is kept bit for bit.)
    if (spec.origin_error || joint_offset.any()) {
      setArmQpos(q);
      mj_kinematics(m, d);
      p_trocar = Eigen::Vector3d(d->xpos[3 * optical_body], d->xpos[3 * optical_body + 1], d->xpos[3 * optical_body + 2]);
    }
    p_port_rest = p_trocar;
    for (auto& p : instruments) p.insertion_m = -0.02;  // withdrawn
    if (steps_per_measurement > 0) measure();
    captureIfDue();
  }

  ~Impl() {
    stopCamera();
    if (gl_ready) {
      try {
        gl->makeCurrent();
        mjr_freeContext(&render_context);
        gl->release();
      } catch (const SimError&) {
        // The GL context is gone already: nothing of it to free.
      }
      mjv_freeScene(&scene);
    }
    if (camera_d) mj_deleteData(camera_d);
    if (d) mj_deleteData(d);
    if (m) mj_deleteModel(m);
  }

  void loadMujoco() {
    installMujocoHandlers();
    // MuJoCo 2.2 loads XML from a (virtual) file: put the text into a VFS, no temporary files.
    mjVFS vfs;
    mj_defaultVFS(&vfs);
    const char* name = "pivot_world.xml";
    if (mj_makeEmptyFileVFS(&vfs, name, static_cast<int>(mjcf.size())) != 0) {
      mj_deleteVFS(&vfs);
      throw SimError("MuJoCo VFS: cannot allocate the model file");
    }
    const int file = mj_findFileVFS(&vfs, name);
    std::memcpy(vfs.filedata[file], mjcf.data(), mjcf.size());
    char error[1024] = "";
    m = mj_loadXML(name, &vfs, error, sizeof error);
    mj_deleteVFS(&vfs);
    if (!m) throw SimError(std::string("MuJoCo could not compile the generated world: ") + error);
    d = mj_makeData(m);
    camera_d = mj_makeData(m);
    for (const auto& joint : model.jointNames()) {
      const int id = mj_name2id(m, mjOBJ_JOINT, joint.c_str());
      if (id < 0) throw SimError("joint '" + joint + "' missing from the MuJoCo world");
      qpos_address.push_back(m->jnt_qposadr[id]);
      dof_address.push_back(m->jnt_dofadr[id]);
    }
    auto mocap = [this](const char* body) {
      const int id = mj_name2id(m, mjOBJ_BODY, body);
      if (id < 0 || m->body_mocapid[id] < 0) throw SimError(std::string("mocap body missing: ") + body);
      return m->body_mocapid[id];
    };
    phantom_mocap = mocap("phantom");
    organs_mocap = mocap("organs");
    instrument_mocap = {mocap("instrument_0"), mocap("instrument_1")};
    endoscope_camera = mj_name2id(m, mjOBJ_CAMERA, "endoscope");
    overview_camera = mj_name2id(m, mjOBJ_CAMERA, "overview");
    scope_light = mj_name2id(m, mjOBJ_LIGHT, "scope_light");
    field_stop_mask_geom = mj_name2id(m, mjOBJ_GEOM, "field_stop_mask");
    if (field_stop_mask_geom >= 0 && m->vis.map.znear * m->stat.extent >= detail::kFieldStopMaskDepth) {
      throw SimError("the field-stop mask lies in front of the near clipping plane");
    }
    room_lights = {mj_name2id(m, mjOBJ_LIGHT, "room_key"), mj_name2id(m, mjOBJ_LIGHT, "room_fill")};
    shaft_body = mj_name2id(m, mjOBJ_BODY, scope.link_i.c_str());
    optical_body = mj_name2id(m, mjOBJ_BODY, scope.link_optical.c_str());
    if (endoscope_camera < 0 || overview_camera < 0 || scope_light < 0 || shaft_body < 0 || optical_body < 0) {
      throw SimError("the generated world lacks its camera, light or scope bodies");
    }
  }

  void loadTexture() {
    const int size = options.texture_size_px;
    const std::string& path = cond.image.texture_path.empty() ? options.texture_path : cond.image.texture_path;
    if (!path.empty()) {
      cv::Mat image = cv::imread(path, cv::IMREAD_COLOR);
      if (image.empty()) throw SimError("cannot read texture image '" + path + "'");
      cv::resize(image, texture, cv::Size(size, size), 0, 0, cv::INTER_AREA);
    } else {
      texture = generateTissueTexture(size, options.texture_seed);
    }
    // Real tissue has fewer, softer features than the procedural texture (README §Conditions, tissue texture).
    if (cond.image.texture_blur_px > 0.0) {
      cv::GaussianBlur(texture, texture, cv::Size(), cond.image.texture_blur_px * size / 1024.0);
    }
    const int id = mj_name2id(m, mjOBJ_TEXTURE, "tissue");
    if (id < 0 || m->tex_width[id] != size || m->tex_height[id] != size) throw SimError("tissue texture slot missing");
    cv::Mat rgb;
    cv::cvtColor(texture, rgb, cv::COLOR_BGR2RGB);
    // MuJoCo's texture rows run bottom-up (OpenGL); flip so images keep their orientation on the mesh.
    cv::flip(rgb, rgb, 0);
    std::memcpy(m->tex_rgb + m->tex_adr[id], rgb.data, static_cast<std::size_t>(size) * static_cast<std::size_t>(size) * 3);
  }

  // ---------------------------------------------------------------- time
  double time() const { return static_cast<double>(steps) * dt; }

  void advanceTo(double t) {
    // Steps whose time is ≤ t (with a small tolerance against rounding of t).
    const auto target = static_cast<std::int64_t>(std::floor(t / dt + 1e-6));
    while (steps < target) physicsStep();
  }

  void physicsStep() {
    ++steps;
    const double t = time();
    // Dead time: a command reaches the joint servo dead_time_s after it was sent.
    while (!pending.empty() && pending.front().time + cond.arm.dead_time_s <= t + 1e-9) {
      q_ref = pending.front().q;
      pending.pop_front();
    }
    const double wn = 2.0 * std::numbers::pi * cond.arm.servo_natural_frequency_hz;
    if (wn > 0.0) {
      // The LBR's joint servo as a second-order system, speed saturated at the velocity limits
      // (semi-implicit Euler; ω dt ≤ 0.2 at the defaults).
      const double zeta = cond.arm.servo_damping_ratio;
      for (Eigen::Index j = 0; j < q.size(); ++j) {
        const double acceleration = wn * wn * (q_ref[j] - q[j]) - 2.0 * zeta * wn * qd[j];
        qd[j] = std::clamp(qd[j] + acceleration * dt, -qd_max[j], qd_max[j]);
        q[j] += qd[j] * dt;
      }
    } else {
      // FRI position mode, exact world: the joint controller pulls towards the command with a
      // first-order lag, at most at the velocity limits (q̇ = sat((q_cmd − q)/τ)).
      const double tau = options.joint_time_constant_s;
      const double alpha = tau > 0.0 ? 1.0 - std::exp(-dt / tau) : 1.0;
      for (Eigen::Index j = 0; j < q.size(); ++j) {
        const double max_step = qd_max[j] * dt;
        const double delta = std::clamp(alpha * (q_ref[j] - q[j]), -max_step, max_step);
        q[j] += delta;
        qd[j] = delta / dt;
      }
    }
    if (phantom_moving) {
      const double s = phantom_move_duration > 0 ? smoothstep((t - phantom_move_start) / phantom_move_duration) : 1.0;
      phantom.rotation_rad = phantom_from.rotation_rad + s * (phantom_to.rotation_rad - phantom_from.rotation_rad);
      phantom.tilt_rad = phantom_from.tilt_rad + s * (phantom_to.tilt_rad - phantom_from.tilt_rad);
      if (s >= 1.0) phantom_moving = false;
    }
    for (int k = 0; k < kInstruments; ++k) updateInstrument(k, t);
    if (steps_per_measurement > 0 && steps % steps_per_measurement == 0) measure();
    captureIfDue();
  }

  // ---------------------------------------------------------------- sensors (conditions.arm)
  double breathAt(double t) const {
    const PatientConditions& p = cond.patient;
    if (p.port_amplitude_m == 0.0 && p.organ_amplitude_m == 0.0) return 0.0;
    return std::sin(breathingAngle(p, t));
  }
  Eigen::Vector3d portAt(double breath) const {
    return p_port_rest + cond.patient.port_amplitude_m * breath * Eigen::Vector3d::UnitZ();
  }

  void setArmQpos(const Eigen::VectorXd& q_arm, mjData* data) const {
    for (std::size_t j = 0; j < qpos_address.size(); ++j) {
      const auto i = static_cast<Eigen::Index>(j);
      data->qpos[qpos_address[j]] = q_arm[i] + joint_offset[i];
    }
  }
  void setArmQpos(const Eigen::VectorXd& q_arm) { setArmQpos(q_arm, d); }

  /// The shaft and the wall at @p s; mj_kinematics must have run on @p s (true kinematics).
  Wall wallFromKinematics(const WorldState& s) const {
    Wall w;
    // The endoscope camera sits at the optical body's origin (cam_xpos needs mj_camlight; xpos does not).
    w.p_tip = Eigen::Vector3d(d->xpos[3 * optical_body], d->xpos[3 * optical_body + 1], d->xpos[3 * optical_body + 2]);
    w.p_i = Eigen::Vector3d(d->xpos[3 * shaft_body], d->xpos[3 * shaft_body + 1], d->xpos[3 * shaft_body + 2]);
    w.axis = (w.p_tip - w.p_i).normalized();
    w.p_port = portAt(s.breath);
    w.p_rcm = w.p_i + (w.p_port - w.p_i).dot(w.axis) * w.axis;
    w.deviation = (w.p_rcm - w.p_port).norm();
    w.insertion = (w.p_tip - w.p_port).dot(w.axis);
    const double along = (w.p_port - w.p_i).dot(w.axis);
    w.contact = along >= 0.0 && w.insertion >= -1e-9;  // the port lies on the shaft, between x_i and the tip
    // The wall pulls the shaft back towards the port: F = k (p_port − p_rcm), lateral to the shaft.
    w.force = w.contact ? Eigen::Vector3d(cond.patient.wall_stiffness_n_per_m * (w.p_port - w.p_rcm))
                        : Eigen::Vector3d::Zero();
    return w;
  }

  /// τ_ext = J_cᵀ F: the joint torques of the wall force at the contact point (true kinematics, current d).
  Eigen::VectorXd externalTorque(const Wall& w) const {
    Eigen::VectorXd tau = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(dof_address.size()));
    if (!w.contact || w.force.squaredNorm() == 0.0) return tau;
    std::vector<mjtNum> jacp(static_cast<std::size_t>(3 * m->nv));
    mjtNum point[3] = {w.p_rcm.x(), w.p_rcm.y(), w.p_rcm.z()};
    mj_jac(m, d, jacp.data(), nullptr, point, optical_body);
    for (std::size_t j = 0; j < dof_address.size(); ++j) {
      double sum = 0.0;
      for (int k = 0; k < 3; ++k) sum += jacp[static_cast<std::size_t>(k * m->nv + dof_address[j])] * w.force[k];
      tau[static_cast<Eigen::Index>(j)] = sum;
    }
    return tau;
  }

  void fault(const std::string& reason) {
    if (faulted) return;
    faulted = true;
    fault_reason = reason;
    ++violations.faults;
    pending.clear();
    q_ref = q;  // the drives brake where they are
  }

  /// One FRI sample: encoder quantisation and noise, velocity by differences, τ_ext with noise, and the
  /// CommandGuard's check of the measured step.
  void measure() {
    const ArmConditions& a = cond.arm;
    const double period = static_cast<double>(steps_per_measurement) * dt;
    Eigen::VectorXd qm = q;
    for (Eigen::Index j = 0; j < qm.size(); ++j) {
      if (a.encoder_noise_sigma_rad > 0.0) qm[j] += a.encoder_noise_sigma_rad * gaussian(sensor_rng);
      if (a.encoder_resolution_rad > 0.0) qm[j] = std::round(qm[j] / a.encoder_resolution_rad) * a.encoder_resolution_rad;
    }
    measured.velocity = has_measurement ? Eigen::VectorXd((qm - q_measured_previous) / period)
                                        : Eigen::VectorXd(Eigen::VectorXd::Zero(qm.size()));
    if (a.command_guard && has_measurement && !faulted) {
      for (Eigen::Index j = 0; j < qm.size(); ++j) {
        if (std::abs(qm[j] - q_measured_previous[j]) > qd_max[j] * period * (1.0 + 1e-6) + 4.0 * a.encoder_resolution_rad) {
          fault("CommandGuard: measured step of joint " + model.jointNames()[static_cast<std::size_t>(j)] +
                " beyond its velocity limit × sample time");
          break;
        }
      }
    }
    if (a.measure_external_torque) {
      const WorldState s = currentState();
      setArmQpos(q);
      mj_kinematics(m, d);
      mj_comPos(m, d);
      Eigen::VectorXd tau = externalTorque(wallFromKinematics(s));
      for (Eigen::Index j = 0; j < tau.size(); ++j) tau[j] += a.torque_noise_sigma_nm * gaussian(sensor_rng);
      measured.external_torque = tau;
    } else {
      measured.external_torque.resize(0);
    }
    q_measured_previous = qm;
    has_measurement = true;
    measured.position = qm;
    measured.time_s = time();
    ++measured.sequence;
    measured.valid = !faulted;
  }

  servo::JointState readJointState() {
    if (steps_per_measurement > 0) return measured;
    servo::JointState s;  // the exact world: the state of this instant
    s.time_s = time();
    s.position = q;
    s.velocity = qd;
    s.sequence = static_cast<std::uint64_t>(steps);
    s.valid = !faulted;
    return s;
  }

  void updateInstrument(int k, double t) {
    const auto& path = paths[static_cast<std::size_t>(k)];
    if (path.empty()) return;
    if (t <= path.front().time_s) {
      instruments[static_cast<std::size_t>(k)] = path.front().pose;
      return;
    }
    for (std::size_t i = 1; i < path.size(); ++i) {
      if (t <= path[i].time_s) {
        const double span = path[i].time_s - path[i - 1].time_s;
        const double s = span > 0 ? (t - path[i - 1].time_s) / span : 1.0;
        instruments[static_cast<std::size_t>(k)] = lerp(path[i - 1].pose, path[i].pose, s);
        return;
      }
    }
    instruments[static_cast<std::size_t>(k)] = path.back().pose;
  }

  void captureIfDue() {
    const double exposure = std::min(cond.image.exposure_time_s, 0.9 / options.camera_rate_hz);
    const auto tick = static_cast<std::int64_t>(std::floor(time() * options.camera_rate_hz + 1e-9));
    if (exposure > 0.0 && !has_exposure_start && tick <= camera_tick &&
        time() + 1e-9 >= static_cast<double>(camera_tick + 1) / options.camera_rate_hz - exposure) {
      exposure_start_state = currentState();  // the next frame's exposure opens
      has_exposure_start = true;
    }
    if (tick <= camera_tick) return;
    camera_tick = tick;
    capture_state = currentState();
    capture_exposure_state = exposure_start_state;
    capture_has_exposure_start = has_exposure_start;
    has_exposure_start = false;
    capture_time = time();
    capture_step = steps;
    ++capture_sequence;
  }

  WorldState currentState() const { return {q, phantom, instruments, breathAt(time())}; }

  // ---------------------------------------------------------------- arm commands
  bool command(const Eigen::Ref<const Eigen::VectorXd>& q_command) {
    const auto reject = [this] {
      ++violations.rejected;
      q_target = q;  // hold where the arm is
      setReference(q);
      has_command = true;
      last_command_time = time();
      return false;
    };
    if (faulted) {
      ++violations.rejected;  // the connection is down: nothing reaches the arm
      return false;
    }
    if (q_command.size() != model.nq() || !q_command.allFinite()) return reject();
    if ((q_command.array() < q_lower.array()).any() || (q_command.array() > q_upper.array()).any()) {
      ++violations.position;
      if (cond.arm.command_guard) {
        ++violations.rejected;
        fault("CommandGuard: joint position command outside the limits");
        return false;
      }
      return reject();
    }
    const double t = time();
    const double period = std::max(has_command ? t - last_command_time : 0.0, options.command_period_s);
    const Eigen::VectorXd& reference = has_command ? q_target : q;
    const double ratio = ((q_command - reference).array().abs() / (period * qd_max.array())).maxCoeff();
    violations.max_velocity_ratio = std::max(violations.max_velocity_ratio, ratio);
    if (ratio > 1.0 + 1e-9) {
      ++violations.velocity;  // exact world: accepted, but the arm saturates at the limit
      if (cond.arm.command_guard) {
        ++violations.rejected;
        fault("CommandGuard: joint position step beyond velocity limit × period");
        return false;
      }
    }
    q_target = q_command;
    setReference(q_command);
    has_command = true;
    last_command_time = t;
    return true;
  }

  void setReference(const Eigen::VectorXd& q_new) {
    if (cond.arm.dead_time_s <= 0.0) {
      q_ref = q_new;
      return;
    }
    if (pending.size() > 4096) pending.pop_front();  // a runaway caller: keep the newest
    pending.push_back({time(), q_new});
  }

  // ---------------------------------------------------------------- poses
  /// The phantom's frame; its origin is the port, displaced by breathing (@p breath, see WorldState).
  Eigen::Isometry3d phantomTransform(const PhantomPose& p, double breath = 0.0) const {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translation() = portAt(breath);
    T.linear() = (Eigen::AngleAxisd(p.tilt_rad, Eigen::Vector3d::UnitX()) *
                  Eigen::AngleAxisd(p.rotation_rad, Eigen::Vector3d::UnitZ()) *
                  Eigen::AngleAxisd(layout.heading_rad, Eigen::Vector3d::UnitZ()))
                     .toRotationMatrix();
    return T;
  }
  /// The organs' frame: the phantom's at rest, moved by the organs' own breathing (not the port's).
  Eigen::Isometry3d organsTransform(const PhantomPose& p, double breath) const {
    Eigen::Isometry3d T = phantomTransform(p);
    T.translation() += cond.patient.organ_amplitude_m * breath * Eigen::Vector3d::UnitZ();
    return T;
  }

  Eigen::Isometry3d instrumentTipTransform(int k, const InstrumentPose& pose, const PhantomPose& phantom_pose,
                                           double breath = 0.0) const {
    const auto idx = static_cast<std::size_t>(k);
    const Eigen::Vector3d a = layout.instrument_axis_phantom[idx];
    const Eigen::Vector3d h = Eigen::Vector3d::UnitZ().cross(a).normalized();
    // Positive pitch raises the tip (a rotation about h by +θ lowers it).
    const Eigen::Vector3d dir_phantom = Eigen::AngleAxisd(pose.yaw_rad, Eigen::Vector3d::UnitZ()) *
                                        (Eigen::AngleAxisd(-pose.pitch_rad, h) * a);
    const Eigen::Isometry3d T_wp = phantomTransform(phantom_pose, breath);
    const Eigen::Vector3d dir = (T_wp.linear() * dir_phantom).normalized();
    const Eigen::Vector3d port = T_wp * layout.port_phantom[idx];
    Eigen::Vector3d x = T_wp.linear().col(2).cross(dir);
    if (x.norm() < 1e-9) x = Eigen::Vector3d::UnitX();
    x.normalize();
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear().col(0) = x;
    T.linear().col(1) = dir.cross(x);
    T.linear().col(2) = dir;
    T.translation() = port + pose.insertion_m * dir;
    return T;
  }

  /// Poses @p data (the simulation's own d, or the camera's render thread's) at @p s: kinematics, cameras, lights.
  void applyToMujoco(const WorldState& s, mjData* data) const {
    setArmQpos(s.q, data);
    auto setMocap = [data](int id, const Eigen::Isometry3d& T) {
      const Eigen::Quaterniond qt(T.linear());
      for (int i = 0; i < 3; ++i) data->mocap_pos[3 * id + i] = T.translation()[i];
      data->mocap_quat[4 * id + 0] = qt.w();
      data->mocap_quat[4 * id + 1] = qt.x();
      data->mocap_quat[4 * id + 2] = qt.y();
      data->mocap_quat[4 * id + 3] = qt.z();
    };
    setMocap(phantom_mocap, phantomTransform(s.phantom, s.breath));
    setMocap(organs_mocap, organsTransform(s.phantom, s.breath));
    for (int k = 0; k < kInstruments; ++k) {
      setMocap(instrument_mocap[static_cast<std::size_t>(k)],
               instrumentTipTransform(k, s.instruments[static_cast<std::size_t>(k)], s.phantom, s.breath));
    }
    mj_kinematics(m, data);
    mj_comPos(m, data);
    mj_camlight(m, data);
  }

  // ---------------------------------------------------------------- rendering
  void ensureGl() {
    if (gl_ready) return;
    gl = detail::createHeadlessContext(m->vis.global.offwidth, m->vis.global.offheight);
    {
      std::lock_guard lock(gl_name_mutex);
      gl_name = gl->backend();
    }
    mjv_defaultScene(&scene);
    mjv_defaultOption(&vis_options);
    mjr_defaultContext(&render_context);
    mjv_makeScene(m, &scene, 4000);
    mjr_makeContext(m, &render_context, mjFONTSCALE_100);
    mjr_setBuffer(mjFB_OFFSCREEN, &render_context);
    if (render_context.currentBuffer != mjFB_OFFSCREEN) throw SimError("MuJoCo: no offscreen framebuffer");
    scene.flags[mjRND_SHADOW] = 0;
    scene.flags[mjRND_REFLECTION] = 0;
    scene.flags[mjRND_SKYBOX] = 0;
    scene.flags[mjRND_FOG] = 0;
    // The tissue's minification (ImageConditions::texture_filter); MuJoCo makes every texture trilinear.
    std::vector<unsigned> textures_2d;
    for (int i = 0; i < render_context.ntexture; ++i) {
      if (render_context.textureType[i] == mjTEXTURE_2D) textures_2d.push_back(render_context.texture[i]);
    }
    gl->setMinificationFilter(textures_2d.data(), static_cast<int>(textures_2d.size()),
                              trilinearTextureFilter(cond.image));
    gl_ready = true;
  }

  enum class View { Endoscope, Overview };

  /// Renders @p state from @p view; returns RGB rows bottom-up.
  /// @p data: the mjData to pose at @p state (the camera's render thread renders with its own).
  cv::Mat renderRaw(const WorldState& state, View view, mjData* data, cv::Mat* depth_bottom_up = nullptr) {
    std::lock_guard<std::mutex> lock(render_mutex);
    if (!gl_ready) {
      ensureGl();
    } else {
      gl->makeCurrent();
    }
    struct Release {
      detail::GlContext& gl;
      ~Release() { gl.release(); }
    } release{*gl};
    applyToMujoco(state, data);
    const bool endoscope = view == View::Endoscope;
    // The cavity is dark: the endoscope sees only by its own light.
    m->light_active[scope_light] = 1;
    for (int id : room_lights) m->light_active[id] = endoscope ? 0 : 1;
    for (int g = 0; g < mjNGROUP; ++g) vis_options.geomgroup[g] = 0;
    vis_options.geomgroup[detail::kGroupCommon] = 1;
    vis_options.geomgroup[detail::kGroupRobot] = 1;
    vis_options.geomgroup[endoscope ? detail::kGroupEndoscopeOnly : detail::kGroupOverviewOnly] = 1;
    vis_options.geomgroup[detail::kGroupFieldStopMask] = endoscope ? 1 : 0;
    mjvCamera camera;
    mjv_defaultCamera(&camera);
    camera.type = mjCAMERA_FIXED;
    camera.fixedcamid = endoscope ? endoscope_camera : overview_camera;
    mjv_updateScene(m, data, &vis_options, nullptr, &camera, mjCAT_ALL, &scene);
    if (endoscope && field_stop_mask_geom >= 0) maskFirst();
    const cv::Size size = endoscope ? optics.renderSize() : cv::Size(options.overview_width_px, options.overview_height_px);
    const mjrRect viewport{0, 0, size.width, size.height};
    mjr_render(viewport, &scene, &render_context);
    cv::Mat rgb(size, CV_8UC3);
    if (depth_bottom_up) depth_bottom_up->create(size, CV_32F);
    mjr_readPixels(rgb.data, depth_bottom_up ? depth_bottom_up->ptr<float>() : nullptr, viewport, &render_context);
    return rgb;
  }

  /// The field-stop mask (Options::cull_outside_field_stop) first: mjr_render draws the opaque geoms in the
  /// scene's order, so the depth test then rejects every fragment behind the mask, and the renderer shades
  /// only the pixels a frame reads. The frame is the same bit for bit (SimRender.TheFieldStopMaskDoesNotChangeTheFrame).
  void maskFirst() {
    for (int i = 0; i < scene.ngeom; ++i) {
      if (scene.geoms[i].objtype != mjOBJ_GEOM || scene.geoms[i].objid != field_stop_mask_geom) continue;
      std::rotate(scene.geoms, scene.geoms + i, scene.geoms + i + 1);
      return;
    }
  }

  /// The true optical frame (OpenCV axes) of @p s, and the distance along its axis to the first surface.
  Eigen::Isometry3d cameraPose(const WorldState& s, mjData* data, double* depth = nullptr) const {
    applyToMujoco(s, data);
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    const mjtNum* p = data->cam_xpos + 3 * endoscope_camera;
    const mjtNum* R = data->cam_xmat + 9 * endoscope_camera;
    T.translation() << p[0], p[1], p[2];
    Eigen::Matrix3d R_wc;
    R_wc << R[0], R[1], R[2], R[3], R[4], R[5], R[6], R[7], R[8];
    T.linear() = R_wc * kMujocoToOptical;
    if (depth) {
      mjtByte groups[mjNGROUP] = {0};
      groups[detail::kGroupCommon] = 1;
      groups[detail::kGroupEndoscopeOnly] = 1;
      // From 1 cm ahead: the scope's own cannula is not what the camera looks at.
      constexpr double kSkip = 0.01;
      const Eigen::Vector3d z = T.linear().col(2);
      mjtNum origin[3] = {p[0] + kSkip * z.x(), p[1] + kSkip * z.y(), p[2] + kSkip * z.z()};
      mjtNum direction[3] = {z.x(), z.y(), z.z()};
      int geom = -1;
      const mjtNum distance = mj_ray(m, data, origin, direction, groups, 1, -1, &geom);
      *depth = kSkip + (distance > 0 ? distance : 0.1);
    }
    return T;
  }

  /// Image motion of the view centre between the exposure's start and end (raw-frame pixels): the
  /// surface point on the optical axis at the end, projected at the start.
  cv::Point2d motionBlur(const WorldState& start, const WorldState& end, mjData* data) const {
    double depth = 0.0;
    const Eigen::Isometry3d T1 = cameraPose(end, data, &depth);
    const Eigen::Isometry3d T0 = cameraPose(start, data);
    const Eigen::Vector3d P = T1 * Eigen::Vector3d(0, 0, depth);
    const Eigen::Vector3d c0 = T0.inverse() * P;
    if (c0.z() <= 1e-4) return {0, 0};
    const double fx = camera_model.K(0, 0), fy = camera_model.K(1, 1);
    return {-fx * c0.x() / c0.z(), -fy * c0.y() / c0.z()};
  }

  /// The camera's first stage (its GL thread's; camera_d is its own): motion blur from the poses over the
  /// exposure, the GL render and its read-back (with depth when highlights are on).
  RawFrame renderStage(CameraJob job) {
    const ImageConditions& ic = cond.image;
    RawFrame raw;
    if (job.has_exposure_start && ic.exposure_time_s > 0.0) raw.blur_px = motionBlur(job.exposure_start, job.state, camera_d);
    const auto t0 = std::chrono::steady_clock::now();
    raw.rgb = renderRaw(job.state, View::Endoscope, camera_d, ic.specular > 0.0 ? &raw.depth : nullptr);
    raw.render_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    raw.job = std::move(job);
    return raw;
  }

  /// The camera's second stage (its optics thread's; ae_gain is its own): highlights, optics, saturation,
  /// auto exposure, JPEG. @p frame_truth: what the frame went through.
  cv::Mat opticsStage(const RawFrame& raw, FrameTruth& frame_truth) {
    const ImageConditions& ic = cond.image;
    detail::FrameEffects fx;
    fx.blur_px = raw.blur_px;
    fx.gain = ae_gain;
    fx.black_level = ic.black_level;
    fx.haze = ic.haze;
    using Clock = std::chrono::steady_clock;
    const auto seconds = [](Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); };
    const Clock::time_point t1 = Clock::now();
    if (ic.specular > 0.0) fx.highlight_bottom_up = highlights(raw.rgb, raw.depth);
    const Clock::time_point t2 = Clock::now();
    cv::Mat out;
    optics.apply(raw.rgb, static_cast<std::uint64_t>(raw.job.step), out, fx);
    const Clock::time_point t3 = Clock::now();
    frame_truth.render_s = raw.render_s;
    frame_truth.highlights_s = ic.specular > 0.0 ? seconds(t1, t2) : 0.0;
    frame_truth.optics_s = seconds(t2, t3);
    frame_truth.motion_blur_px = fx.blur_px;
    frame_truth.exposure_gain = fx.gain;
    frame_truth.saturated_fraction = saturatedFraction(out);
    if (ic.ae_rate > 0.0) {
      // Auto exposure: the next frame's gain moves the mean inside the FOV towards the target.
      const double level = std::max(1.0, optics.meanInsideFov(out) - ic.black_level);
      ae_gain = std::clamp(ae_gain * std::pow(std::max(1.0, ic.ae_target - ic.black_level) / level, ic.ae_rate),
                           1.0 / ic.ae_max_gain, ic.ae_max_gain);
    }
    if (ic.jpeg_quality > 0) {
      std::vector<std::uint8_t> buffer;
      cv::imencode(".jpg", out, buffer, {cv::IMWRITE_JPEG_QUALITY, ic.jpeg_quality});
      out = cv::imdecode(buffer, cv::IMREAD_COLOR);
    }
    frame_truth.finish_s = seconds(t3, Clock::now());
    return out;
  }

  /// Wet tissue's highlights of the tip light (conditions.image.specular): the light sits at the camera, so
  /// a surface reflects it into the lens where its normal points back along the viewing ray. Normals from
  /// the rendered depth (smoothed over the mesh facets); a Phong lobe cosᵉ with the tip light's fall-off
  /// adds white light at the sensor (after the optics' vignetting), which saturates on the brightest
  /// spots. The spots move with the camera. Returns grey levels per pixel of the render (rows bottom-up).
  cv::Mat highlights(const cv::Mat& rgb_bottom_up, const cv::Mat& depth_buffer) const {
    const ImageConditions& ic = cond.image;
    const double extent = m->stat.extent;
    const float zn = static_cast<float>(m->vis.map.znear * extent), zf = static_cast<float>(m->vis.map.zfar * extent);
    // At a quarter of the render's resolution: normals of the smooth surface, not of the mesh facets. Only the
    // render pixels inside the (grown) footprint are read, each with weight highlight_weight: a small pixel is
    // the weighted mean of its block and the smoothing uses the weights it met (EdgeAwareSmoother), so what
    // lies beyond the footprint (the field-stop mask, or whatever else was rendered there) changes nothing.
    // Inside, away from its edge, the values are those of plain area averages and a plain Gaussian.
    constexpr int kReduce = kHighlightReduce;
    constexpr float kNoData = std::numeric_limits<float>::infinity();
    constexpr float kWhole = detail::EdgeAwareSmoother::kWhole;
    const cv::Mat& weight = highlight_weight_small;
    cv::Mat small;
    cv::multiply(depth_buffer, highlight_weight, small);
    cv::resize(small, small, weight.size(), 0, 0, cv::INTER_AREA);
    cv::Mat z(small.size(), CV_32F);
    const auto metric = [zn, zf](float d) { return zn * zf / (zf - d * (zf - zn)); };  // GL depth → metres
    for (int r = 0; r < z.rows; ++r) {
      const float* d_row = small.ptr<float>(r);
      const float* w_row = weight.ptr<float>(r);
      float* z_row = z.ptr<float>(r);
      for (int c = 0; c < z.cols; ++c) {
        // Metric depth times the weight: a whole block's as it is, a partial one's from its inside pixels' mean.
        const float w = w_row[c];
        if (w >= kWhole) {
          z_row[c] = metric(d_row[c]);
        } else if (w > 0.0f) {
          z_row[c] = w * metric(d_row[c] / w);
        } else {
          z_row[c] = 0.0f;
        }
      }
    }
    // Near the footprint's edge the smoothing sees the surface on one side only: a plane fitted with the same
    // weights gives the smoothed depth there (a weighted mean would be biased where the surface slopes).
    highlight_smoother.apply(z, kNoData);
    // Wet mucosa is not smooth: its relief follows the tissue's pattern. The rendered shading's gradient
    // tilts the normals (by up to ~kRelief rad per full-scale step), giving the many small highlights
    // of real tissue, attached to it. Small pixels without any weight take the depth-smoothing's normalised
    // mean of the grey levels around them (the gradient then does not jump at the footprint's edge).
    constexpr float kRelief = 3.0f;
    cv::Mat grey, grey_smooth, gx, gy;
    cv::cvtColor(rgb_bottom_up, grey, cv::COLOR_RGB2GRAY);
    grey.convertTo(grey, CV_32F);
    cv::multiply(grey, highlight_weight, grey);
    cv::resize(grey, grey, weight.size(), 0, 0, cv::INTER_AREA);  // Σ w g per block
    cv::GaussianBlur(grey, grey_smooth, cv::Size(), kHighlightDepthSigma);
    for (int r = 0; r < grey.rows; ++r) {
      const float* w_row = weight.ptr<float>(r);
      const float* s_row = highlight_smoother.smoothedWeight().ptr<float>(r);
      const float* smooth_row = grey_smooth.ptr<float>(r);
      float* g_row = grey.ptr<float>(r);
      for (int c = 0; c < grey.cols; ++c) {
        // Whole blocks rounded to a grey level, as an 8-bit image's area average is.
        const float w = w_row[c];
        if (w >= kWhole) {
          g_row[c] = static_cast<float>(cvRound(g_row[c]));
        } else if (w > 0.0f) {
          g_row[c] /= w;
        } else {
          g_row[c] = s_row[c] > detail::EdgeAwareSmoother::kMinWeight ? smooth_row[c] / s_row[c] : 0.0f;
        }
      }
    }
    cv::Sobel(grey, gx, CV_32F, 1, 0, 3, kRelief / (8.0 * 255.0));
    cv::Sobel(grey, gy, CV_32F, 0, 1, 3, kRelief / (8.0 * 255.0));
    const float f = static_cast<float>(optics.renderFocalPx()) / kReduce;
    const float centre = 0.5f * static_cast<float>(z.cols) - 0.5f;
    const float exponent = static_cast<float>(ic.specular_exponent);
    const float strength = static_cast<float>(255.0 * ic.specular * options.light_intensity);
    const float z_ref = 0.05f;  // m: the fall-off is normalised at 5 cm
    cv::Mat lobe(z.size(), CV_32F, cv::Scalar(0));
    for (int r = 1; r + 1 < z.rows; ++r) {
      const float* above = z.ptr<float>(r + 1);
      const float* row = z.ptr<float>(r);
      const float* below = z.ptr<float>(r - 1);
      float* out = lobe.ptr<float>(r);
      const float* rx = gx.ptr<float>(r);
      const float* ry = gy.ptr<float>(r);
      const float y = (static_cast<float>(r) - centre) / f;  // rows bottom-up: a y-up camera frame
      for (int c = 1; c + 1 < z.cols; ++c) {
        const float depth = row[c];
        if (!(depth < 0.5f * zf)) continue;  // the background, or no data (kNoData)
        if (row[c + 1] == kNoData || row[c - 1] == kNoData || above[c] == kNoData || below[c] == kNoData) continue;
        const float x = (static_cast<float>(c) - centre) / f;
        const float zu = 0.5f * (row[c + 1] - row[c - 1]), zv = 0.5f * (above[c] - below[c]);
        // P = z (x, y, 1); P_u = z_u (x, y, 1) + z (1/f, 0, 0); P_v = z_v (x, y, 1) + z (0, 1/f, 0).
        const float ux = zu * x + depth / f, uy = zu * y, uz = zu;
        const float vx = zv * x, vy = zv * y + depth / f, vz = zv;
        float nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
        float n_norm = std::sqrt(nx * nx + ny * ny + nz * nz);
        if (n_norm <= 0.0f) continue;
        if (nz > 0.0f) n_norm = -n_norm;  // towards the camera
        nx = nx / n_norm + rx[c];
        ny = ny / n_norm + ry[c];
        nz = nz / n_norm;
        n_norm = std::sqrt(nx * nx + ny * ny + nz * nz);
        const float p2 = x * x + y * y + 1.0f;
        const float cosine = std::abs(nx * x + ny * y + nz) / (n_norm * std::sqrt(p2));
        const float falloff = std::min(1.0f, (z_ref * z_ref) / (depth * depth * p2));
        out[c] = strength * std::pow(cosine, exponent) * falloff;
      }
    }
    cv::Mat full;
    cv::resize(lobe, full, depth_buffer.size(), 0, 0, cv::INTER_LINEAR);
    return full;
  }

  double saturatedFraction(const cv::Mat& bgr) const {
    const cv::Point2d c = camera_model.fov_centre_px;
    const double r2 = camera_model.fov_radius_px * camera_model.fov_radius_px;
    std::size_t inside = 0, saturated = 0;
    for (int v = 0; v < bgr.rows; v += 2) {
      const std::uint8_t* row = bgr.ptr<std::uint8_t>(v);
      for (int u = 0; u < bgr.cols; u += 2) {
        if ((u - c.x) * (u - c.x) + (v - c.y) * (v - c.y) > r2) continue;
        ++inside;
        if (row[3 * u] >= 250 && row[3 * u + 1] >= 250 && row[3 * u + 2] >= 250) ++saturated;
      }
    }
    return inside ? static_cast<double>(saturated) / static_cast<double>(inside) : 0.0;
  }

  // ---------------------------------------------------------------- the camera threads
  // Every endoscope render (frames and renderEndoscope()) runs on the camera's two threads, in the order
  // asked for: auto exposure sees the frames in that order, as before, so the pixels do not depend on who
  // asks or when.
  // The caller may go on while a frame's pixels are made (requestFrame, then waitFrame): the simulated
  // world advances while the GL render and the optics of the last frame run.

  /// Starts the pixels of the newest captured frame (once per frame); @p header gets its sequence and time,
  /// no pixels. Called from the thread that advances the world. Rethrows a failure of the camera's threads (GL).
  void requestFrame(servo::Frame& header) {
    header.image.release();
    header.sequence = capture_sequence;
    header.time_s = capture_time;
    if (capture_sequence == 0) return;  // nothing captured yet: no pixels, as before
    // requested_sequence: the world thread's own copy of submitted_sequence, so that a request for a frame
    // already asked for (every control tick while servoing) takes no lock.
    if (requested_sequence == capture_sequence) return;
    CameraJob job;
    job.state = capture_state;
    job.has_exposure_start = capture_has_exposure_start;
    if (capture_has_exposure_start) job.exposure_start = capture_exposure_state;
    job.step = capture_step;
    job.sequence = capture_sequence;
    job.time_s = capture_time;
    submit(std::move(job));
    requested_sequence = capture_sequence;
  }

  /// Fills @p frame's pixels (a frame from requestFrame), waiting for them. false if the frame is no longer
  /// kept (more than kKeptFrames newer ones were made). Any thread. Rethrows a failure of the camera's threads.
  bool waitFrame(servo::Frame& frame) {
    if (frame.sequence == 0) return true;
    std::unique_lock lock(camera_mutex);
    if (frame.sequence > submitted_sequence) return false;  // never asked for
    camera_changed.wait(lock, [&] { return camera_failure || camera_stopping || completed_sequence >= frame.sequence; });
    if (camera_failure) std::rethrow_exception(camera_failure);
    for (auto it = camera_results.rbegin(); it != camera_results.rend(); ++it) {
      if (it->sequence != frame.sequence) continue;
      frame.image = it->image;
      frame.time_s = it->time_s;
      return true;
    }
    return false;
  }

  /// waitFrame without the wait: false while the pixels are being made; true once the camera is done with
  /// the frame: its pixels in frame.image, or none if it was lost (or never asked for).
  bool pollFrame(servo::Frame& frame) {
    {
      std::lock_guard lock(camera_mutex);
      if (camera_failure) std::rethrow_exception(camera_failure);
      if (frame.sequence <= submitted_sequence && completed_sequence < frame.sequence) return false;
    }
    if (!waitFrame(frame)) frame.image.release();
    return true;
  }

  /// Starts an overview render of the current state on the camera's render thread (replacing one asked for
  /// before and not yet taken); pollOverview gives it.
  void requestOverview() {
    CameraJob job;
    job.state = currentState();
    job.kind = JobKind::Overview;
    submit(std::move(job));
  }
  /// The overview asked for last, once made (then it is taken: the next call gives false until another).
  bool pollOverview(cv::Mat& image) {
    std::lock_guard lock(camera_mutex);
    if (camera_failure) std::rethrow_exception(camera_failure);
    if (!overview_done) return false;
    image = overview_image;
    overview_image.release();
    overview_done = false;
    return true;
  }

  bool latestFrame(servo::Frame& frame) {
    requestFrame(frame);
    if (!waitFrame(frame)) throw SimError("endoscope frame " + std::to_string(frame.sequence) + " was lost");
    return true;
  }

  /// A one-off render of @p state (Simulation::renderEndoscope), in order with the frames.
  cv::Mat renderNow(const WorldState& state, std::int64_t frame_index) {
    CameraJob job;
    job.kind = JobKind::OneOff;
    job.state = state;
    job.step = frame_index;
    const std::uint64_t id = submit(std::move(job));
    std::unique_lock lock(camera_mutex);
    camera_changed.wait(lock, [&] { return camera_failure || camera_stopping || completed_job >= id; });
    if (camera_failure) std::rethrow_exception(camera_failure);
    return oneoff_image;
  }

  FrameTruth lastFrameTruth() {
    std::lock_guard lock(camera_mutex);
    return frame_truth;
  }

  std::uint64_t submit(CameraJob job) {
    std::unique_lock lock(camera_mutex);
    if (camera_failure) std::rethrow_exception(camera_failure);
    if (!render_thread.joinable()) {
      render_thread = std::thread([this] { renderLoop(); });
      optics_thread = std::thread([this] { opticsLoop(); });
    }
    // Back-pressure: the world is never more than kMaxQueuedFrames frames ahead of its camera.
    camera_changed.wait(lock, [&] { return camera_failure || camera_jobs.size() < kMaxQueuedFrames; });
    if (camera_failure) std::rethrow_exception(camera_failure);
    job.id = ++submitted_job;
    if (job.kind == JobKind::Frame) submitted_sequence = job.sequence;
    if (job.kind == JobKind::Overview) {  // the newest overview replaces the one not yet taken
      overview_job = job.id;
      overview_done = false;
      overview_image.release();
    }
    camera_jobs.push_back(std::move(job));
    lock.unlock();
    camera_changed.notify_all();
    return submitted_job;
  }

  // A failure of either stage stops the camera: every waiter, and the next request, get it.
  void cameraFailed(std::exception_ptr failure) {
    {
      std::lock_guard lock(camera_mutex);
      camera_failure = std::move(failure);
    }
    camera_changed.notify_all();
  }

  /// Waits for the next item of @p queue and takes it; false once the camera stops or failed.
  template <class T>
  bool takeNext(std::deque<T>& queue, T& item) {
    {
      std::unique_lock lock(camera_mutex);
      camera_changed.wait(lock, [&] { return camera_stopping || camera_failure || !queue.empty(); });
      if (camera_stopping || camera_failure) return false;
      item = std::move(queue.front());
      queue.pop_front();
    }
    camera_changed.notify_all();  // a place in the queue
    return true;
  }

  void renderLoop() {
    for (CameraJob job; takeNext(camera_jobs, job);) {
      if (job.kind == JobKind::Overview) {
        // No optics: finished here, without waiting for the optics thread.
        cv::Mat image;
        try {
          image = detail::Optics::toBgrTopDown(renderRaw(job.state, View::Overview, camera_d));
        } catch (...) {
          cameraFailed(std::current_exception());
          return;
        }
        {
          std::lock_guard lock(camera_mutex);
          if (job.id == overview_job) {
            overview_image = image;
            overview_done = true;
          }
        }
        camera_changed.notify_all();
        continue;
      }
      RawFrame raw;
      try {
        raw = renderStage(std::move(job));
      } catch (...) {
        cameraFailed(std::current_exception());
        return;
      }
      {
        std::unique_lock lock(camera_mutex);
        // One render ahead of the optics at most: the two stages overlap, the memory stays bounded.
        camera_changed.wait(lock, [&] { return camera_stopping || camera_failure || raw_frames.size() < 2; });
        if (camera_stopping || camera_failure) return;
        raw_frames.push_back(std::move(raw));
      }
      camera_changed.notify_all();
    }
  }

  void opticsLoop() {
    for (RawFrame raw; takeNext(raw_frames, raw);) {
      FrameTruth truth;
      cv::Mat image;
      try {
        image = opticsStage(raw, truth);
      } catch (...) {
        cameraFailed(std::current_exception());
        return;
      }
      {
        std::lock_guard lock(camera_mutex);
        truth.sequence = raw.job.sequence;
        frame_truth = truth;
        if (raw.job.kind == JobKind::OneOff) {
          oneoff_image = image;
        } else {
          camera_results.push_back({raw.job.sequence, raw.job.time_s, image});
          if (camera_results.size() > kKeptFrames) camera_results.pop_front();
          completed_sequence = raw.job.sequence;
        }
        completed_job = raw.job.id;
      }
      camera_changed.notify_all();
    }
  }

  void stopCamera() {
    {
      std::lock_guard lock(camera_mutex);
      camera_stopping = true;
    }
    camera_changed.notify_all();
    if (render_thread.joinable()) render_thread.join();
    if (optics_thread.joinable()) optics_thread.join();
  }

  // ---------------------------------------------------------------- ground truth
  GroundTruth groundTruth() {
    const WorldState s = currentState();
    GroundTruth g;
    g.time_s = time();
    g.q = q;
    g.T_world_camera = cameraPose(s, d);
    const Wall w = wallFromKinematics(s);
    g.p_trocar_world = w.p_port;
    g.p_rcm_world = w.p_rcm;
    g.rcm_deviation_m = w.deviation;
    g.insertion_m = w.insertion;
    g.phantom = phantom;
    g.T_world_phantom = phantomTransform(phantom, s.breath);
    g.T_world_tissue = organsTransform(phantom, s.breath);
    g.instruments = instruments;
    for (int k = 0; k < kInstruments; ++k) {
      g.T_world_instrument_tip[static_cast<std::size_t>(k)] =
          instrumentTipTransform(k, instruments[static_cast<std::size_t>(k)], phantom, s.breath);
    }
    g.p_port_rest_world = p_port_rest;
    g.wall_force_world = w.force;
    g.wall_force_n = w.force.norm();
    g.organ_offset_m = cond.patient.organ_amplitude_m * s.breath;
    g.external_torque = externalTorque(w);
    g.joint_offset_rad = joint_offset;
    g.hand_eye_error = hand_eye_error;
    g.arm_fault = faulted;
    g.arm_fault_reason = fault_reason;
    return g;
  }

  // ---------------------------------------------------------------- inverse kinematics (helpers)
  Eigen::VectorXd solveCameraPose(const Eigen::Isometry3d& target, const Eigen::VectorXd& seed) const {
    Eigen::VectorXd x = seed;
    Eigen::Matrix<double, 6, Eigen::Dynamic> J(6, model.nq());
    for (int iteration = 0; iteration < 200; ++iteration) {
      robot::forwardKinematics(model, kinematics, x);
      const Eigen::Isometry3d& T = kinematics.linkPose(optical_link);
      Eigen::Matrix<double, 6, 1> e;
      e.head<3>() = target.translation() - T.translation();
      const Eigen::AngleAxisd aa(target.linear() * T.linear().transpose());
      e.tail<3>() = aa.angle() * aa.axis();
      if (e.head<3>().norm() < 1e-7 && e.tail<3>().norm() < 1e-7) {
        if ((x.array() < q_lower.array()).any() || (x.array() > q_upper.array()).any()) break;
        return x;
      }
      robot::linkJacobian(model, kinematics, optical_link, J);
      const double damping = 1e-4;
      const Eigen::MatrixXd JJt = J * J.transpose() + damping * Eigen::MatrixXd::Identity(6, 6);
      Eigen::VectorXd dx = J.transpose() * JJt.ldlt().solve(e);
      const double n = dx.norm();
      if (n > 0.2) dx *= 0.2 / n;
      x += dx;
    }
    throw SimError("solveCameraPose: no solution within the joint limits");
  }

  Eigen::VectorXd configurationAboutTrocar(double insertion, double pan, double tilt, double roll) const {
    const Eigen::Matrix3d R0 = T_world_camera0.linear();
    const Eigen::Matrix3d R = R0 * (Eigen::AngleAxisd(pan, Eigen::Vector3d::UnitY()) *
                                    Eigen::AngleAxisd(tilt, Eigen::Vector3d::UnitX()) *
                                    Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()))
                                       .toRotationMatrix();
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = R;
    // About the trocar as the model sees it (its tip at q_initial): solveCameraPose is inverse kinematics on
    // the controller's model, so aiming it at the true port would put the true tip off the port by the
    // arm's kinematic errors (1.5 mm in the realistic world); this way (0, 0, 0, 0) is q_initial exactly
    // and the true scope passes through the true port as at the start. (Identical in the ideal world.)
    T.translation() = T_world_camera0.translation() + insertion * R.col(2);
    return solveCameraPose(T, options.q_initial);
  }
};

// ---------------------------------------------------------------- public API

Simulation::Simulation(const Options& options) : impl_(std::make_unique<Impl>(options)) {}
Simulation::~Simulation() = default;

const Options& Simulation::options() const { return impl_->options; }
double Simulation::time() const { return impl_->time(); }
void Simulation::step(double dt_s) { impl_->advanceTo(impl_->time() + dt_s); }
void Simulation::advanceTo(double time_s) { impl_->advanceTo(time_s); }

servo::RobotInterface& Simulation::robot() { return impl_->robot_port; }
servo::CameraSource& Simulation::endoscopeCamera() { return impl_->camera_port; }
void Simulation::requestEndoscopeFrame(servo::Frame& header) { impl_->requestFrame(header); }
bool Simulation::waitEndoscopeFrame(servo::Frame& frame) { return impl_->waitFrame(frame); }
bool Simulation::pollEndoscopeFrame(servo::Frame& frame) { return impl_->pollFrame(frame); }
void Simulation::requestOverview() { impl_->requestOverview(); }
bool Simulation::pollOverview(cv::Mat& image) { return impl_->pollOverview(image); }
servo::Clock& Simulation::clock() { return impl_->clock_port; }
const EndoscopeCameraModel& Simulation::endoscopeCameraModel() const { return impl_->camera_model; }

cv::Mat Simulation::renderEndoscope() { return impl_->renderNow(impl_->currentState(), impl_->steps); }
cv::Mat Simulation::renderEndoscopeIdeal() {
  return detail::Optics::toBgrTopDown(impl_->renderRaw(impl_->currentState(), Impl::View::Endoscope, impl_->d));
}
cv::Mat Simulation::overviewImage() {
  return detail::Optics::toBgrTopDown(impl_->renderRaw(impl_->currentState(), Impl::View::Overview, impl_->d));
}
std::string Simulation::glBackend() const {
  std::lock_guard lock(impl_->gl_name_mutex);  // not render_mutex: never waits for a render
  return impl_->gl_name;
}

void Simulation::setPhantomPose(const PhantomPose& pose) {
  impl_->phantom = pose;
  impl_->phantom_moving = false;
}
void Simulation::movePhantomTo(const PhantomPose& target, double duration_s) {
  impl_->phantom_from = impl_->phantom;
  impl_->phantom_to = target;
  impl_->phantom_move_start = impl_->time();
  impl_->phantom_move_duration = std::max(0.0, duration_s);
  impl_->phantom_moving = true;
  if (duration_s <= 0.0) setPhantomPose(target);
}
PhantomPose Simulation::phantomPose() const { return impl_->phantom; }

void Simulation::setInstrumentPose(int instrument, const InstrumentPose& pose) {
  if (instrument < 0 || instrument >= kInstruments) throw std::out_of_range("instrument index");
  impl_->paths[static_cast<std::size_t>(instrument)].clear();
  impl_->instruments[static_cast<std::size_t>(instrument)] = pose;
}
void Simulation::setInstrumentPath(int instrument, std::vector<InstrumentWaypoint> path) {
  if (instrument < 0 || instrument >= kInstruments) throw std::out_of_range("instrument index");
  for (std::size_t i = 1; i < path.size(); ++i) {
    if (path[i].time_s < path[i - 1].time_s) throw std::invalid_argument("instrument path times must not decrease");
  }
  const auto idx = static_cast<std::size_t>(instrument);
  // Start from where the instrument is, so a path beginning later does not jump.
  if (!path.empty() && path.front().time_s > impl_->time()) {
    path.insert(path.begin(), InstrumentWaypoint{impl_->time(), impl_->instruments[idx]});
  }
  impl_->paths[idx] = std::move(path);
  impl_->updateInstrument(instrument, impl_->time());
}
InstrumentPose Simulation::instrumentPose(int instrument) const {
  if (instrument < 0 || instrument >= kInstruments) throw std::out_of_range("instrument index");
  return impl_->instruments[static_cast<std::size_t>(instrument)];
}

GroundTruth Simulation::groundTruth() const { return impl_->groundTruth(); }
LimitViolations Simulation::limitViolations() const { return impl_->violations; }
void Simulation::resetLimitViolations() { impl_->violations = {}; }
FrameTruth Simulation::frameTruth() const { return impl_->lastFrameTruth(); }
void Simulation::placeArm(const Eigen::VectorXd& q) {
  Impl& s = *impl_;
  if (q.size() != s.model.nq() || !q.allFinite() || (q.array() < s.q_lower.array()).any() ||
      (q.array() > s.q_upper.array()).any()) {
    throw std::invalid_argument("placeArm: wrong size, non-finite or outside the joint limits");
  }
  s.q = q;
  s.qd.setZero();
  s.q_target = q;
  s.q_ref = q;
  s.pending.clear();
  s.has_command = false;
  s.has_measurement = false;
  if (s.steps_per_measurement > 0) s.measure();
}
void Simulation::clearArmFault() {
  Impl& s = *impl_;
  s.faulted = false;
  s.fault_reason.clear();
  s.q_target = s.q;
  s.q_ref = s.q;
  s.has_command = false;
  if (s.steps_per_measurement > 0) s.measured.valid = true;
}
const cv::Mat& Simulation::tissueTexture() const { return impl_->texture; }
const std::string& Simulation::mjcf() const { return impl_->mjcf; }

Eigen::VectorXd Simulation::solveCameraPose(const Eigen::Isometry3d& T_world_camera,
                                            const Eigen::VectorXd& q_seed) const {
  return impl_->solveCameraPose(T_world_camera, q_seed);
}
Eigen::VectorXd Simulation::configurationAboutTrocar(double insertion_m, double pan_rad, double tilt_rad,
                                                     double roll_rad) const {
  return impl_->configurationAboutTrocar(insertion_m, pan_rad, tilt_rad, roll_rad);
}

vision::CameraModel toVisionCameraModel(const EndoscopeCameraModel& camera) {
  Eigen::Matrix3d K;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) K(r, c) = camera.K(r, c);
  }
  vision::Vector5d D;
  for (int k = 0; k < 5; ++k) D[k] = camera.D(0, k);
  return vision::makeCameraModel(K, D, camera.image_size, "simulated_storz_endoscope");
}

}  // namespace pivot::sim
