#include <pivot/sim/simulation.hpp>

#include "gl_context.hpp"
#include "optics.hpp"
#include "scene.hpp"

#include <pivot/robot/endoscope.hpp>
#include <pivot/robot/kinematics.hpp>

#include <mujoco/mujoco.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <mutex>

namespace pivot::sim {
namespace {

constexpr int kInstruments = 2;

/// The raw-frame camera model: the scope's calibration (models/storz_<scope>_endoscope_camera.yaml, the
/// authors' ost.yaml of reference §7.4) scaled from its size to endoscope_size_px (pixel centres:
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
  cam.fov_centre_px = {o.fov_centre_x * N, o.fov_centre_y * N};
  cam.fov_radius_px = o.fov_radius * N;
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

}  // namespace

struct Simulation::Impl {
  // ---------------------------------------------------------------- state
  struct WorldState {
    Eigen::VectorXd q;
    PhantomPose phantom;
    std::array<InstrumentPose, kInstruments> instruments;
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
  int phantom_mocap = -1;
  std::array<int, kInstruments> instrument_mocap{-1, -1};
  int endoscope_camera = -1, overview_camera = -1;
  std::vector<int> room_lights;
  int scope_light = -1;
  int shaft_body = -1, optical_body = -1;

  // GL, created on the first render.
  std::unique_ptr<detail::GlContext> gl;
  mjvScene scene{};
  mjvOption vis_options{};
  mjrContext render_context{};
  bool gl_ready = false;
  std::mutex render_mutex;

  // Time and arm.
  std::int64_t steps = 0;
  double dt = 0.001;
  Eigen::Isometry3d T_world_camera0 = Eigen::Isometry3d::Identity();
  Eigen::Vector3d p_trocar = Eigen::Vector3d::Zero();
  Eigen::VectorXd q, qd, q_target, q_lower, q_upper, qd_max;
  bool has_command = false;
  double last_command_time = 0.0;
  LimitViolations violations;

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
  servo::Frame rendered_frame;

  // Ports.
  struct RobotPort final : servo::RobotInterface {
    Impl* impl;
    explicit RobotPort(Impl* i) : impl(i) {}
    servo::JointState readJointState() override {
      servo::JointState s;
      s.time_s = impl->time();
      s.position = impl->q;
      s.velocity = impl->qd;
      s.valid = true;
      return s;
    }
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

  explicit Impl(const Options& o)
      : options(o),
        scope(robot::endoscopeByName(o.scope)),
        model(loadModel(o)),
        kinematics(model),
        camera_model(makeCameraModel(o)),
        optics(opticsConfig(o)) {
    if (options.urdf_path.empty()) options.urdf_path = robot::defaultUrdfPath();
    if (options.q_initial.size() == 0) options.q_initial = robot::authorsStartConfiguration();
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

    // The trocar: the scope tip at the start configuration (λ = 1, reference §7.3).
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
    mjcf = detail::buildMjcf(spec, layout);

    loadMujoco();
    loadTexture();
    for (auto& p : instruments) p.insertion_m = -0.02;  // withdrawn
    captureIfDue();
  }

  ~Impl() {
    if (gl_ready) {
      gl->makeCurrent();
      mjr_freeContext(&render_context);
      mjv_freeScene(&scene);
      gl->release();
    }
    if (d) mj_deleteData(d);
    if (m) mj_deleteModel(m);
  }

  void loadMujoco() {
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
    for (const auto& joint : model.jointNames()) {
      const int id = mj_name2id(m, mjOBJ_JOINT, joint.c_str());
      if (id < 0) throw SimError("joint '" + joint + "' missing from the MuJoCo world");
      qpos_address.push_back(m->jnt_qposadr[id]);
    }
    auto mocap = [this](const char* body) {
      const int id = mj_name2id(m, mjOBJ_BODY, body);
      if (id < 0 || m->body_mocapid[id] < 0) throw SimError(std::string("mocap body missing: ") + body);
      return m->body_mocapid[id];
    };
    phantom_mocap = mocap("phantom");
    instrument_mocap = {mocap("instrument_0"), mocap("instrument_1")};
    endoscope_camera = mj_name2id(m, mjOBJ_CAMERA, "endoscope");
    overview_camera = mj_name2id(m, mjOBJ_CAMERA, "overview");
    scope_light = mj_name2id(m, mjOBJ_LIGHT, "scope_light");
    room_lights = {mj_name2id(m, mjOBJ_LIGHT, "room_key"), mj_name2id(m, mjOBJ_LIGHT, "room_fill")};
    shaft_body = mj_name2id(m, mjOBJ_BODY, scope.link_i.c_str());
    optical_body = mj_name2id(m, mjOBJ_BODY, scope.link_optical.c_str());
    if (endoscope_camera < 0 || overview_camera < 0 || scope_light < 0 || shaft_body < 0 || optical_body < 0) {
      throw SimError("the generated world lacks its camera, light or scope bodies");
    }
  }

  void loadTexture() {
    const int size = options.texture_size_px;
    if (!options.texture_path.empty()) {
      cv::Mat image = cv::imread(options.texture_path, cv::IMREAD_COLOR);
      if (image.empty()) throw SimError("cannot read texture image '" + options.texture_path + "'");
      cv::resize(image, texture, cv::Size(size, size), 0, 0, cv::INTER_AREA);
    } else {
      texture = generateTissueTexture(size, options.texture_seed);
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
    // FRI position mode: the joint controller pulls towards the command with a first-order lag,
    // at most at the velocity limits (eq.: q̇ = sat((q_cmd − q)/τ)).
    const double tau = options.joint_time_constant_s;
    const double alpha = tau > 0.0 ? 1.0 - std::exp(-dt / tau) : 1.0;
    for (Eigen::Index j = 0; j < q.size(); ++j) {
      const double max_step = qd_max[j] * dt;
      const double delta = std::clamp(alpha * (q_target[j] - q[j]), -max_step, max_step);
      q[j] += delta;
      qd[j] = delta / dt;
    }
    const double t = time();
    if (phantom_moving) {
      const double s = phantom_move_duration > 0 ? smoothstep((t - phantom_move_start) / phantom_move_duration) : 1.0;
      phantom.rotation_rad = phantom_from.rotation_rad + s * (phantom_to.rotation_rad - phantom_from.rotation_rad);
      phantom.tilt_rad = phantom_from.tilt_rad + s * (phantom_to.tilt_rad - phantom_from.tilt_rad);
      if (s >= 1.0) phantom_moving = false;
    }
    for (int k = 0; k < kInstruments; ++k) updateInstrument(k, t);
    captureIfDue();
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
    const auto tick = static_cast<std::int64_t>(std::floor(time() * options.camera_rate_hz + 1e-9));
    if (tick <= camera_tick) return;
    camera_tick = tick;
    capture_state = currentState();
    capture_time = time();
    capture_step = steps;
    ++capture_sequence;
  }

  WorldState currentState() const { return {q, phantom, instruments}; }

  // ---------------------------------------------------------------- arm commands
  bool command(const Eigen::Ref<const Eigen::VectorXd>& q_command) {
    const auto reject = [this] {
      ++violations.rejected;
      q_target = q;  // hold where the arm is
      has_command = true;
      last_command_time = time();
      return false;
    };
    if (q_command.size() != model.nq() || !q_command.allFinite()) return reject();
    if ((q_command.array() < q_lower.array()).any() || (q_command.array() > q_upper.array()).any()) {
      ++violations.position;
      return reject();
    }
    const double t = time();
    const double period = std::max(has_command ? t - last_command_time : 0.0, options.command_period_s);
    const Eigen::VectorXd& reference = has_command ? q_target : q;
    const double ratio = ((q_command - reference).array().abs() / (period * qd_max.array())).maxCoeff();
    violations.max_velocity_ratio = std::max(violations.max_velocity_ratio, ratio);
    if (ratio > 1.0 + 1e-9) ++violations.velocity;  // accepted, but the arm saturates at the limit
    q_target = q_command;
    has_command = true;
    last_command_time = t;
    return true;
  }

  // ---------------------------------------------------------------- poses
  Eigen::Isometry3d phantomTransform(const PhantomPose& p) const {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translation() = p_trocar;
    T.linear() = (Eigen::AngleAxisd(p.tilt_rad, Eigen::Vector3d::UnitX()) *
                  Eigen::AngleAxisd(p.rotation_rad, Eigen::Vector3d::UnitZ()) *
                  Eigen::AngleAxisd(layout.heading_rad, Eigen::Vector3d::UnitZ()))
                     .toRotationMatrix();
    return T;
  }

  Eigen::Isometry3d instrumentTipTransform(int k, const InstrumentPose& pose, const PhantomPose& phantom_pose) const {
    const auto idx = static_cast<std::size_t>(k);
    const Eigen::Vector3d a = layout.instrument_axis_phantom[idx];
    const Eigen::Vector3d h = Eigen::Vector3d::UnitZ().cross(a).normalized();
    // Positive pitch raises the tip (a rotation about h by +θ lowers it).
    const Eigen::Vector3d dir_phantom = Eigen::AngleAxisd(pose.yaw_rad, Eigen::Vector3d::UnitZ()) *
                                        (Eigen::AngleAxisd(-pose.pitch_rad, h) * a);
    const Eigen::Isometry3d T_wp = phantomTransform(phantom_pose);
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

  void applyToMujoco(const WorldState& s) {
    for (std::size_t j = 0; j < qpos_address.size(); ++j) d->qpos[qpos_address[j]] = s.q[static_cast<Eigen::Index>(j)];
    auto setMocap = [this](int id, const Eigen::Isometry3d& T) {
      const Eigen::Quaterniond qt(T.linear());
      for (int i = 0; i < 3; ++i) d->mocap_pos[3 * id + i] = T.translation()[i];
      d->mocap_quat[4 * id + 0] = qt.w();
      d->mocap_quat[4 * id + 1] = qt.x();
      d->mocap_quat[4 * id + 2] = qt.y();
      d->mocap_quat[4 * id + 3] = qt.z();
    };
    setMocap(phantom_mocap, phantomTransform(s.phantom));
    for (int k = 0; k < kInstruments; ++k) {
      setMocap(instrument_mocap[static_cast<std::size_t>(k)],
               instrumentTipTransform(k, s.instruments[static_cast<std::size_t>(k)], s.phantom));
    }
    mj_kinematics(m, d);
    mj_comPos(m, d);
    mj_camlight(m, d);
  }

  // ---------------------------------------------------------------- rendering
  void ensureGl() {
    if (gl_ready) return;
    gl = detail::createHeadlessContext(m->vis.global.offwidth, m->vis.global.offheight);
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
    gl_ready = true;
  }

  enum class View { Endoscope, Overview };

  /// Renders @p state from @p view; returns RGB rows bottom-up.
  cv::Mat renderRaw(const WorldState& state, View view) {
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
    applyToMujoco(state);
    const bool endoscope = view == View::Endoscope;
    // The cavity is dark: the endoscope sees only by its own light.
    m->light_active[scope_light] = 1;
    for (int id : room_lights) m->light_active[id] = endoscope ? 0 : 1;
    for (int g = 0; g < mjNGROUP; ++g) vis_options.geomgroup[g] = 0;
    vis_options.geomgroup[detail::kGroupCommon] = 1;
    vis_options.geomgroup[detail::kGroupRobot] = 1;
    vis_options.geomgroup[endoscope ? detail::kGroupEndoscopeOnly : detail::kGroupOverviewOnly] = 1;
    mjvCamera camera;
    mjv_defaultCamera(&camera);
    camera.type = mjCAMERA_FIXED;
    camera.fixedcamid = endoscope ? endoscope_camera : overview_camera;
    mjv_updateScene(m, d, &vis_options, nullptr, &camera, mjCAT_ALL, &scene);
    const cv::Size size = endoscope ? optics.renderSize() : cv::Size(options.overview_width_px, options.overview_height_px);
    const mjrRect viewport{0, 0, size.width, size.height};
    mjr_render(viewport, &scene, &render_context);
    cv::Mat rgb(size, CV_8UC3);
    mjr_readPixels(rgb.data, nullptr, viewport, &render_context);
    return rgb;
  }

  cv::Mat renderEndoscope(const WorldState& state, std::int64_t frame_index) {
    const cv::Mat raw = renderRaw(state, View::Endoscope);
    cv::Mat out;
    optics.apply(raw, static_cast<std::uint64_t>(frame_index), out);
    return out;
  }

  bool latestFrame(servo::Frame& frame) {
    if (rendered_frame.sequence != capture_sequence) {
      rendered_frame.image = renderEndoscope(capture_state, capture_step);
      rendered_frame.time_s = capture_time;
      rendered_frame.sequence = capture_sequence;
    }
    frame = rendered_frame;
    return true;
  }

  // ---------------------------------------------------------------- ground truth
  GroundTruth groundTruth() {
    applyToMujoco(currentState());
    GroundTruth g;
    g.time_s = time();
    g.q = q;
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    const mjtNum* p = d->cam_xpos + 3 * endoscope_camera;
    const mjtNum* R = d->cam_xmat + 9 * endoscope_camera;
    T.translation() << p[0], p[1], p[2];
    Eigen::Matrix3d R_wc;
    R_wc << R[0], R[1], R[2], R[3], R[4], R[5], R[6], R[7], R[8];
    T.linear() = R_wc * kMujocoToOptical;
    g.T_world_camera = T;
    const Eigen::Vector3d p_i(d->xpos[3 * shaft_body], d->xpos[3 * shaft_body + 1], d->xpos[3 * shaft_body + 2]);
    const Eigen::Vector3d p_tip = T.translation();
    const Eigen::Vector3d axis = (p_tip - p_i).normalized();
    g.p_trocar_world = p_trocar;
    g.p_rcm_world = p_i + (p_trocar - p_i).dot(axis) * axis;
    g.rcm_deviation_m = (g.p_rcm_world - p_trocar).norm();
    g.insertion_m = (p_tip - p_trocar).dot(axis);
    g.phantom = phantom;
    g.T_world_phantom = phantomTransform(phantom);
    g.instruments = instruments;
    for (int k = 0; k < kInstruments; ++k) {
      g.T_world_instrument_tip[static_cast<std::size_t>(k)] =
          instrumentTipTransform(k, instruments[static_cast<std::size_t>(k)], phantom);
    }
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
    T.translation() = p_trocar + insertion * R.col(2);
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
servo::Clock& Simulation::clock() { return impl_->clock_port; }
const EndoscopeCameraModel& Simulation::endoscopeCameraModel() const { return impl_->camera_model; }

cv::Mat Simulation::renderEndoscope() { return impl_->renderEndoscope(impl_->currentState(), impl_->steps); }
cv::Mat Simulation::renderEndoscopeIdeal() {
  return detail::Optics::toBgrTopDown(impl_->renderRaw(impl_->currentState(), Impl::View::Endoscope));
}
cv::Mat Simulation::overviewImage() {
  return detail::Optics::toBgrTopDown(impl_->renderRaw(impl_->currentState(), Impl::View::Overview));
}
std::string Simulation::glBackend() const { return impl_->gl ? impl_->gl->backend() : ""; }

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
