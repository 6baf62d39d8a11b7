// Procedural tissue texture: a base of multi-scale value noise mapped to mucosa colours, fat patches,
// branching vessels at several calibres and fine capillaries, glandular speckle. Everything derives
// from one 64-bit seed through mt19937_64 (whose output sequence the C++ standard fixes), and only
// deterministic OpenCV operations follow, so the same seed gives the same texture, byte for byte.
#include <pivot/sim/simulation.hpp>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

namespace pivot::sim {
namespace {

class Random {
 public:
  explicit Random(std::uint64_t seed) : engine_(seed) {}
  /// Uniform in [0, 1), from the top 53 bits (not std::uniform_real_distribution, whose algorithm
  /// the standard leaves to the library).
  double uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  double normal() {  // Box–Muller
    const double u1 = std::max(uniform(), 1e-300), u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  }

 private:
  std::mt19937_64 engine_;
};

/// fBm value noise in about [-1, 1]: random grids at octaves 2^k cells, bicubically upsampled.
cv::Mat fractalNoise(int size, Random& random, int coarsest_cells, int octaves, double persistence) {
  cv::Mat sum(size, size, CV_32F, cv::Scalar(0));
  double amplitude = 1.0, total = 0.0;
  int cells = coarsest_cells;
  for (int k = 0; k < octaves && cells <= size; ++k, cells *= 2) {
    cv::Mat grid(cells + 3, cells + 3, CV_32F);
    for (int r = 0; r < grid.rows; ++r)
      for (int c = 0; c < grid.cols; ++c) grid.at<float>(r, c) = static_cast<float>(random.uniform(-1.0, 1.0));
    cv::Mat up;
    // Upsample with a border of one cell on each side, then crop, so the cubic ringing stays outside.
    const int big = size * (cells + 3) / cells;
    cv::resize(grid, up, cv::Size(big, big), 0, 0, cv::INTER_CUBIC);
    const int offset = (big - size) / 2;
    sum += up(cv::Rect(offset, offset, size, size)) * amplitude;
    total += amplitude;
    amplitude *= persistence;
  }
  return sum / total;
}

/// One vessel tree as a random walk with persistent heading, tapering and branching.
void drawVessel(cv::Mat& mask, Random& random, cv::Point2d p, double heading, double width, double length,
                int depth) {
  const double step = std::max(2.0, width * 1.5);
  double travelled = 0.0;
  double curvature = 0.0;
  while (travelled < length && width > 0.6) {
    // Tortuous: the turn rate itself wanders (an Ornstein–Uhlenbeck process).
    curvature = 0.9 * curvature + 0.1 * random.normal() * 1.1;
    heading += curvature * step / std::max(width * 6.0, 14.0);
    const cv::Point2d q = p + step * cv::Point2d(std::cos(heading), std::sin(heading));
    cv::line(mask, cv::Point(cvRound(p.x * 16), cvRound(p.y * 16)), cv::Point(cvRound(q.x * 16), cvRound(q.y * 16)),
             cv::Scalar(std::min(0.85, 0.3 + width / 10.0)), std::max(1, cvRound(width)), cv::LINE_AA, 4);
    p = q;
    travelled += step;
    width *= 0.995;
    if (depth < 4 && random.uniform() < 0.03 * step / 2.0) {
      const double side = random.uniform() < 0.5 ? -1.0 : 1.0;
      drawVessel(mask, random, p, heading + side * random.uniform(0.5, 1.2), width * random.uniform(0.4, 0.7),
                 length * random.uniform(0.2, 0.45), depth + 1);
    }
    if (p.x < -50 || p.y < -50 || p.x > mask.cols + 50 || p.y > mask.rows + 50) break;
  }
}

}  // namespace

cv::Mat generateTissueTexture(int size, std::uint64_t seed) {
  if (size < 64) throw SimError("texture size must be at least 64 px");
  Random random(seed);
  const double scale = size / 1024.0;

  // Base mucosa: colour drifts between pink-red and a paler orange; brightness varies on all scales.
  const cv::Mat hue = fractalNoise(size, random, 3, 5, 0.55);
  const cv::Mat shade = fractalNoise(size, random, 6, 7, 0.6);
  const cv::Mat fat = fractalNoise(size, random, 4, 5, 0.5);
  const cv::Mat grain = fractalNoise(size, random, std::max(8, size / 8), 3, 0.7);
  const cv::Mat mottle = fractalNoise(size, random, std::max(8, size / 24), 2, 0.6);  // 1–2 mm mucosal pattern

  // Vessels: a few large trees, many small ones, then capillaries.
  cv::Mat vessels(size, size, CV_32F, cv::Scalar(0));
  const int large = 5, medium = 60, small = 500;
  for (int i = 0; i < large + medium + small; ++i) {
    const double width = (i < large ? random.uniform(5.0, 9.0) : i < large + medium ? random.uniform(2.2, 4.0)
                                                                                     : random.uniform(0.9, 1.8)) *
                         scale;
    const double length = (i < large ? 600.0 : i < large + medium ? 200.0 : 60.0) * scale;
    drawVessel(vessels, random, {random.uniform(0, size), random.uniform(0, size)}, random.uniform(0, 2 * std::numbers::pi),
               width, length, i < large ? 0 : 2);
  }
  cv::GaussianBlur(vessels, vessels, cv::Size(0, 0), 0.9 * scale + 0.3);

  // Glandular speckle: small dark and bright dots.
  cv::Mat speckle(size, size, CV_32F, cv::Scalar(0));
  const int dots = static_cast<int>(14000 * scale * scale);
  for (int i = 0; i < dots; ++i) {
    const cv::Point c(cvRound(random.uniform(0, size) * 16), cvRound(random.uniform(0, size) * 16));
    const double value = random.uniform() < 0.6 ? -1.0 : 1.0;
    cv::circle(speckle, c, cvRound(random.uniform(0.8, 3.5) * scale * 16), cv::Scalar(value), cv::FILLED, cv::LINE_AA, 4);
  }
  cv::GaussianBlur(speckle, speckle, cv::Size(0, 0), 0.7 * scale + 0.2);

  cv::Mat texture(size, size, CV_8UC3);
  for (int r = 0; r < size; ++r) {
    auto* out = texture.ptr<cv::Vec3b>(r);
    const float* h = hue.ptr<float>(r);
    const float* s = shade.ptr<float>(r);
    const float* f = fat.ptr<float>(r);
    const float* g = grain.ptr<float>(r);
    const float* mo = mottle.ptr<float>(r);
    const float* v = vessels.ptr<float>(r);
    const float* d = speckle.ptr<float>(r);
    for (int c = 0; c < size; ++c) {
      // RGB of mucosa between a deep pink and a lighter salmon.
      const double t = std::clamp(0.5 + 0.9 * h[c], 0.0, 1.0);
      double R = 200 * (1 - t) + 228 * t, G = 88 * (1 - t) + 128 * t, B = 92 * (1 - t) + 104 * t;
      // Fat: yellowish where the fat field is high.
      const double fa = 0.8 * std::clamp((f[c] - 0.22) * 2.5, 0.0, 1.0);
      R = R * (1 - fa) + 238 * fa;
      G = G * (1 - fa) + 190 * fa;
      B = B * (1 - fa) + 138 * fa;
      const double brightness = 1.0 + 0.35 * s[c] + 0.3 * mo[c] + 0.2 * g[c] + 0.25 * d[c];
      R *= brightness;
      G *= brightness;
      B *= brightness;
      // Vessels: dark red, larger ones more purple.
      const double vv = std::clamp(static_cast<double>(v[c]), 0.0, 1.0);
      R = R * (1 - vv) + 118 * vv;
      G = G * (1 - vv) + 22 * vv;
      B = B * (1 - vv) + (38 + 40 * vv) * vv;
      out[c] = cv::Vec3b(cv::saturate_cast<uchar>(B), cv::saturate_cast<uchar>(G), cv::saturate_cast<uchar>(R));
    }
  }
  return texture;
}

}  // namespace pivot::sim
