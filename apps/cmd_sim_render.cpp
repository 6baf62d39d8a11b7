// `pivot sim-render`: one frame of the simulator, for inspection.
#include "cli_checks.hpp"
#include "command.hpp"

#include <pivot/sim/simulation.hpp>

#include <opencv2/imgcodecs.hpp>

#include <cstdio>
#include <iostream>
#include <memory>
#include <stdexcept>

namespace pivot::apps {
namespace {

struct SimRenderOptions {
  std::string q_text;
  double insertion = 0.07;
  double pan_deg = 0.0, tilt_deg = 0.0;
  std::string camera = "endoscope";
  std::string out;
  std::string scope = "tilt";
  std::string texture;
  std::uint64_t seed = 1;
  std::uint64_t texture_seed = 7;
  int size = 480;
  double phantom_rotation_deg = 0.0, phantom_tilt_deg = 0.0;
  std::vector<double> instrument_insertion{-0.02, -0.02};
  std::string save_texture, save_mjcf;
  double max_pixels = kDefaultMaxPixels;
  std::string conditions = "realistic";
  std::vector<std::string> overrides;
};

int runSimRender(const SimRenderOptions& o) {
  // Every output's folder before anything is rendered; the texture's size before it is decoded.
  requireOutputFolder(o.out, "--out");
  requireOutputFolder(o.save_texture, "--save-texture");
  requireOutputFolder(o.save_mjcf, "--save-mjcf");
  if (!o.texture.empty()) checkImageSize(o.texture, o.max_pixels);
  sim::Options options;
  options.scope = o.scope;
  options.noise_seed = o.seed;
  options.texture_seed = o.texture_seed;
  options.texture_path = o.texture;
  options.endoscope_size_px = o.size;
  try {
    options.conditions = sim::loadConditions(o.conditions);
    for (const auto& assignment : o.overrides) sim::applyConditionOverride(options.conditions, assignment);
  } catch (const sim::ConditionsError& e) {
    std::cerr << "pivot sim-render: " << e.what() << "\n";
    return 1;
  }
  sim::Simulation simulation(options);

  Eigen::VectorXd q;
  if (o.q_text.empty()) {
    q = simulation.configurationAboutTrocar(o.insertion, o.pan_deg * M_PI / 180.0, o.tilt_deg * M_PI / 180.0);
  } else if (o.q_text == "start") {
    q = simulation.options().q_initial;
  } else {
    const std::vector<double> values = parseDoubleList(o.q_text, "--q");
    q = Eigen::Map<const Eigen::VectorXd>(values.data(), static_cast<Eigen::Index>(values.size()));
  }
  // Put the arm there (a jump command would fault the realistic arm's CommandGuard) and let the world settle.
  try {
    simulation.placeArm(q);
  } catch (const std::invalid_argument&) {
    std::cerr << "pivot sim-render: the joint positions are refused (wrong size or outside the joint limits)\n";
    return 2;
  }
  simulation.setPhantomPose({o.phantom_rotation_deg * M_PI / 180.0, o.phantom_tilt_deg * M_PI / 180.0});
  for (int k = 0; k < 2 && k < static_cast<int>(o.instrument_insertion.size()); ++k) {
    simulation.setInstrumentPose(k, {0.0, 0.0, o.instrument_insertion[static_cast<std::size_t>(k)]});
  }
  simulation.step(3.0);  // long enough for any joint to arrive at its speed limit

  cv::Mat image;
  if (o.camera == "endoscope") {
    image = simulation.renderEndoscope();
  } else if (o.camera == "ideal") {
    image = simulation.renderEndoscopeIdeal();
  } else {
    image = simulation.overviewImage();
  }
  // All outputs or none: each to a temp file beside it, renamed once every one was written.
  AtomicOutputs outputs;
  if (image.empty() || !cv::imwrite(outputs.stage(o.out), image)) throw std::runtime_error("cannot write '" + o.out + "'");
  if (!o.save_texture.empty() && !cv::imwrite(outputs.stage(o.save_texture), simulation.tissueTexture())) {
    throw std::runtime_error("cannot write '" + o.save_texture + "' (--save-texture)");
  }
  if (!o.save_mjcf.empty()) outputs.writeText(o.save_mjcf, simulation.mjcf());
  outputs.commit();
  const sim::GroundTruth truth = simulation.groundTruth();
  const auto& p = truth.T_world_camera.translation();
  std::printf("%s: %dx%d %s frame (GL: %s)\ncamera [m]: (%.6f, %.6f, %.6f)  insertion %.4f m  RCM deviation %.3f mm\n",
              o.out.c_str(), image.cols, image.rows, o.camera.c_str(), simulation.glBackend().c_str(), p.x(), p.y(), p.z(),
              truth.insertion_m, truth.rcm_deviation_m * 1e3);
  if (o.camera == "endoscope") {
    std::printf("conditions %s: highlights %.2f %% of the field of view, wall force %.3f N\n",
                simulation.options().conditions.name.c_str(), 100.0 * simulation.frameTruth().saturated_fraction,
                truth.wall_force_n);
  }
  return 0;
}

const Command sim_render_command{
    "sim-render", "Render one simulator frame (endoscope with optics, ideal pinhole, or overview) to a PNG",
    [](CLI::App& app) -> RunFunction {
      auto o = std::make_shared<SimRenderOptions>();
      app.add_option("--q", o->q_text, "joint positions q1,...,q7 (rad) or 'start'; default: pivot about the trocar");
      app.add_option("--insert", o->insertion, "insertion beyond the trocar along the start axis (m), without --q")
          ->check(finiteIn(-0.5, 0.5));
      app.add_option("--pan", o->pan_deg, "scope pan about the trocar (deg, optical y), without --q")->check(finiteIn(-90, 90));
      app.add_option("--tilt", o->tilt_deg, "scope tilt about the trocar (deg, optical x), without --q")->check(finiteIn(-90, 90));
      app.add_option("--camera", o->camera, "which image")->check(CLI::IsMember({"endoscope", "ideal", "overview"}));
      app.add_option("--out", o->out, "output PNG")->required();
      app.add_option("--scope", o->scope, "endoscope")->check(CLI::IsMember({"tilt", "straight"}));
      app.add_option("--seed", o->seed, "sensor-noise seed");
      app.add_option("--texture-seed", o->texture_seed, "procedural tissue texture seed");
      app.add_option("--texture", o->texture, "use this image as the tissue texture");
      app.add_option("--size", o->size, "raw endoscope frame size (px, square)")->check(CLI::Range(16, 4096));
      app.add_option("--phantom-rotation", o->phantom_rotation_deg, "phantom rotation about the trocar's vertical (deg)")
          ->check(finiteIn(-360, 360));
      app.add_option("--phantom-tilt", o->phantom_tilt_deg, "phantom tilt about world x through the trocar (deg)")
          ->check(finiteIn(-90, 90));
      app.add_option("--instruments", o->instrument_insertion, "insertion of instrument 0 and 1 (m; <= 0 withdrawn)")
          ->expected(2)
          ->check(finiteIn(-1, 1));
      addMaxPixelsOption(app, o->max_pixels);
      app.add_option("--save-texture", o->save_texture, "also write the tissue texture PNG");
      app.add_option("--save-mjcf", o->save_mjcf, "also write the generated MJCF");
      app.add_option("--conditions", o->conditions, "ideal, realistic (default), harsh, or a conditions YAML file");
      app.add_option("--set", o->overrides, "override a condition: section.field=value (repeatable)");
      return [o] { return runSimRender(*o); };
    }};

}  // namespace
}  // namespace pivot::apps
