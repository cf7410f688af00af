#include "flowindi/simulation/camera_renderer.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

#include "flowindi/simulation/random.h"
#include "simd_kernels.h"
#include "validation.h"

namespace flowindi::simulation {
namespace {

// Texel coordinates in fixed point: 8 fractional bits, shifted by kTexelOffset texels, a
// multiple of every tile period, so they stay positive and wrapping is a mask. A frame's texels
// span less than kTexelOffset from the camera's (whole periods are taken off the camera
// position first); farther ones are clamped.
constexpr int kFractionBits = 8;
constexpr double kFractionScale = 1 << kFractionBits;
constexpr double kTexelOffset = 32768.0;  // 2^15 >= the largest texture side, 8192
constexpr double kMaxFixed = 4.0 * kTexelOffset * kFractionScale;  // < 2^31

// A ray parameter predicted from the rows above is accepted after one Newton step when the
// step's error bound is below this [m] (a millionth of a texel).
constexpr double kTerrainTolerance_m = 1e-7;

// Irwin-Hall(4) of uniform bytes: mean 510, standard deviation sqrt(4 (256^2 - 1) / 12).
constexpr double kByteSumStddev = 147.80138;

void Require(bool ok, const std::string& field, const char* range, double value) {
  detail::RequireInRange(ok, "camera." + field, range, value);
}

}  // namespace

void CameraParams::Validate() const {
  const CameraIntrinsics& k = intrinsics;
  Require(k.width_px >= 16 && k.width_px <= 640, "width_px", "[16, 640]", k.width_px);
  Require(k.height_px >= 16 && k.height_px <= 480, "height_px", "[16, 480]", k.height_px);
  Require(k.fx_px > 0.0 && k.fx_px <= 10000.0, "fx_px", "(0, 10000]", k.fx_px);
  Require(k.fy_px > 0.0 && k.fy_px <= 10000.0, "fy_px", "(0, 10000]", k.fy_px);
  Require(std::isfinite(k.cx_px) && k.cx_px >= 0.0 && k.cx_px <= k.width_px - 1.0, "cx_px",
          "[0, width_px - 1]", k.cx_px);
  Require(std::isfinite(k.cy_px) && k.cy_px >= 0.0 && k.cy_px <= k.height_px - 1.0, "cy_px",
          "[0, height_px - 1]", k.cy_px);
  for (int i = 0; i < 3; ++i) {
    Require(std::isfinite(mount_position_m[i]) && std::abs(mount_position_m[i]) <= 1.0,
            "mount_position_m[" + std::to_string(i) + "]", "[-1, 1]", mount_position_m[i]);
  }
  Require(gain >= 0.05 && gain <= 20.0, "gain", "[0.05, 20]", gain);
  Require(offset >= -255.0 && offset <= 255.0, "offset", "[-255, 255]", offset);
  Require(noise_stddev >= 0.0 && noise_stddev <= 50.0, "noise_stddev", "[0, 50]", noise_stddev);
  Require(defocus_sigma_px >= 0.0 && defocus_sigma_px <= 10.0, "defocus_sigma_px", "[0, 10]",
          defocus_sigma_px);
  Require(exposure_s >= 0.0 && exposure_s <= 0.1, "exposure_s", "[0, 0.1]", exposure_s);
  Require(motion_blur_samples >= 1 && motion_blur_samples <= 64, "motion_blur_samples", "[1, 64]",
          motion_blur_samples);
  Require(lod_bias >= -2.0 && lod_bias <= 4.0, "lod_bias", "[-2, 4]", lod_bias);
  Require(lod_blend_band > 0.0 && lod_blend_band <= 1.0, "lod_blend_band", "(0, 1]",
          lod_blend_band);
}

// The camera of one sub-frame, in the surface frame (surfaces translate, never rotate, so its
// axes are the world's).
struct CameraRenderer::Camera {
  Eigen::Vector3d position_m;  // optical centre relative to the surface frame origin
  // Ray of pixel (u, v): ray0 + u * ray_du + v * ray_dv (not normalised).
  Eigen::Vector3d ray0;
  Eigen::Vector3d ray_du;
  Eigen::Vector3d ray_dv;
  bool inside_surface = false;  // the optical centre is under the surface: the frame is black
  bool all_rays_down = true;    // every pixel's ray points below the horizon
  bool monotone = true;         // terrain: each ray crosses the height function once
};

// Trilinear sampling of two pyramid levels (simd_kernels.h).
struct CameraRenderer::Sampler {
  kernels::Level fine;
  kernels::Level coarse;
  std::uint32_t coarse_weight = 0;  // [1/256] share of the coarse level; 0: fine only
};

CameraRenderer::CameraRenderer(const CameraParams& params, Surface surface, Texture texture,
                               std::uint64_t seed)
    : params_(params), surface_(std::move(surface)), texture_(std::move(texture)) {
  params_.Validate();
  kernels::NoiseState noise;
  kernels::SeedNoise(DeriveSeed(seed, "camera.noise"), &noise);
  std::memcpy(noise_state_, noise.s, sizeof(noise_state_));
  const auto width = static_cast<std::size_t>(params_.intrinsics.width_px);
  const auto pixels = width * static_cast<std::size_t>(params_.intrinsics.height_px);
  row_a_.assign(width, 0);
  row_b_.assign(width, 0);
  row_hit_.assign(width, 0);
  row_value_.assign(width, 0);
  if (!surface_.is_flat()) {
    row_x_.assign(width, 0.0);
    row_y_.assign(width, 0.0);
    row_t_.assign(width, 0.0);
    previous_t_.assign(width, 0.0);
    previous2_t_.assign(width, 0.0);
    row_h_.assign(width, 0.0);
    row_hx_.assign(width, 0.0);
    row_hy_.assign(width, 0.0);
  }
  if (params_.exposure_s > 0.0 || params_.defocus_sigma_px > 0.0) accumulator_.assign(pixels, 0);
  if (params_.defocus_sigma_px > 0.0) {
    const int radius = std::max(1, static_cast<int>(std::ceil(3.0 * params_.defocus_sigma_px)));
    std::vector<double> weights(static_cast<std::size_t>(2 * radius + 1));
    double sum = 0.0;
    for (int i = -radius; i <= radius; ++i) {
      const double w =
          std::exp(-0.5 * i * i / (params_.defocus_sigma_px * params_.defocus_sigma_px));
      weights[static_cast<std::size_t>(i + radius)] = w;
      sum += w;
    }
    blur_kernel_.resize(weights.size());
    std::int32_t total = 0;
    for (std::size_t i = 0; i < weights.size(); ++i) {
      blur_kernel_[i] = static_cast<std::int32_t>(std::lround(weights[i] / sum * 65536.0));
      total += blur_kernel_[i];
    }
    blur_kernel_[static_cast<std::size_t>(radius)] += 65536 - total;  // weights sum to exactly 1
    blur_buffer_.assign(pixels, 0);
  }
}

CameraRenderer::Camera CameraRenderer::CameraAt(const VehiclePose& pose,
                                                double t_s) const noexcept {
  const CameraIntrinsics& k = params_.intrinsics;
  const Eigen::Matrix3d camera_to_world = pose.body_to_world * CameraToBody();
  Camera camera;
  camera.position_m =
      pose.position_m + pose.body_to_world * params_.mount_position_m - surface_.Origin(t_s);
  camera.ray_du = camera_to_world.col(0) / k.fx_px;
  camera.ray_dv = camera_to_world.col(1) / k.fy_px;
  camera.ray0 = camera_to_world.col(2) - k.cx_px * camera.ray_du - k.cy_px * camera.ray_dv;
  // The largest off-nadir angle of the image is at a corner (pinhole: straight lines stay
  // straight, and tan(off nadir) has convex level sets on the image plane).
  double max_tan = 0.0;
  const double us[2] = {0.0, k.width_px - 1.0};
  const double vs[2] = {0.0, k.height_px - 1.0};
  for (double u : us) {
    for (double v : vs) {
      const Eigen::Vector3d d = camera.ray0 + u * camera.ray_du + v * camera.ray_dv;
      if (d.z() < -1e-12) {
        max_tan = std::max(max_tan, d.head<2>().norm() / -d.z());
      } else {
        camera.all_rays_down = false;
      }
    }
  }
  const HeightFunction* height = surface_.height_function();
  if (height == nullptr) {
    camera.inside_surface = camera.position_m.z() <= 0.0;
    return camera;
  }
  camera.inside_surface =
      camera.position_m.z() <= height->Height(camera.position_m.x(), camera.position_m.y());
  // A ray meets the terrain once if it descends faster than the terrain can rise:
  // |grad h| * tan(off nadir) < 1.
  camera.monotone = camera.all_rays_down && height->MaxSlope() * max_tan < 0.95;
  return camera;
}

bool CameraRenderer::TerrainHit(const Camera& camera, const Eigen::Vector3d& d, double* t_guess,
                                double* x_m, double* y_m, int* iterations) const noexcept {
  const HeightFunction& height = *surface_.height_function();
  const Eigen::Vector3d& q = camera.position_m;
  if (d.z() > -1e-12) return false;
  const double down = -d.z();
  double lo = std::max(0.0, (q.z() - height.MaxHeight()) / down);
  double hi = (q.z() - height.MinHeight()) / down;
  if (!(hi >= lo)) return false;
  // f(t) = ray height above the terrain: positive before the hit, negative after.
  auto f = [&](double t, double* slope) {
    const HeightFunction::Sample s = height.Evaluate(q.x() + t * d.x(), q.y() + t * d.y());
    ++*iterations;
    *slope = d.z() - s.dh_dx * d.x() - s.dh_dy * d.y();
    return q.z() + t * d.z() - s.height_m;
  };
  double t = lo;
  if (camera.monotone) {
    t = std::clamp(*t_guess, lo, hi);
  } else {
    // March with steps that cannot pass the first crossing (Lipschitz bound), to its vicinity.
    const double rate_bound = down + height.MaxSlope() * d.head<2>().norm();
    for (int i = 0; i < 200; ++i) {
      double slope = 0.0;
      const double value = f(t, &slope);
      if (value < 1e-4) break;
      lo = t;
      t += value / rate_bound;
    }
  }
  // Newton's method kept inside the bracket [lo, hi] that holds the crossing.
  for (int i = 0; i < 40; ++i) {
    double slope = 0.0;
    const double value = f(t, &slope);
    if (value > 0.0) {
      lo = t;
    } else {
      hi = t;
    }
    if (std::abs(value) < 1e-10) break;
    double next = slope < 0.0 ? t - value / slope : 0.5 * (lo + hi);
    if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
    const bool converged = std::abs(next - t) < 1e-11 * (1.0 + t);
    t = next;
    if (converged || hi - lo < 1e-11 * (1.0 + t)) break;
  }
  *t_guess = t;
  *x_m = q.x() + t * d.x();
  *y_m = q.y() + t * d.y();
  return true;
}

double CameraRenderer::ChooseLod(const Camera& camera) const noexcept {
  // Texel coordinates of the central pixel and its right and lower neighbours; the larger of
  // the two steps is the footprint, as graphics hardware chooses its mip level.
  const CameraIntrinsics& k = params_.intrinsics;
  const double sx = texture_.texel_size_x_m();
  const double sy = texture_.texel_size_y_m();
  const double pixels[3][2] = {
      {k.cx_px, k.cy_px}, {k.cx_px + 1.0, k.cy_px}, {k.cx_px, k.cy_px + 1.0}};
  Eigen::Vector2d texel[3];
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3d d =
        camera.ray0 + pixels[i][0] * camera.ray_du + pixels[i][1] * camera.ray_dv;
    double x = 0.0;
    double y = 0.0;
    if (surface_.is_flat()) {
      if (d.z() > -1e-12) return 0.0;
      const double t = camera.position_m.z() / -d.z();
      x = camera.position_m.x() + t * d.x();
      y = camera.position_m.y() + t * d.y();
    } else {
      double t_guess = camera.position_m.z();
      int iterations = 0;
      if (!TerrainHit(camera, d, &t_guess, &x, &y, &iterations)) return 0.0;
    }
    texel[i] = {x / sx, -y / sy};
  }
  const double footprint = std::max((texel[1] - texel[0]).norm(), (texel[2] - texel[0]).norm());
  if (!(footprint > 0.0)) return 0.0;
  return std::clamp(std::log2(footprint) + params_.lod_bias, 0.0,
                    static_cast<double>(texture_.levels() - 1));
}

CameraRenderer::Sampler CameraRenderer::MakeSampler(double lod) const noexcept {
  Sampler sampler;
  const int fine = static_cast<int>(std::floor(lod));
  const int coarse = std::min(fine + 1, texture_.levels() - 1);
  // The coarse level's share rises from 0 to 1 across the top lod_blend_band of the octave.
  const double band = params_.lod_blend_band;
  const double share = std::clamp((lod - fine - (1.0 - band)) / band, 0.0, 1.0);
  sampler.coarse_weight =
      coarse == fine ? 0U : static_cast<std::uint32_t>(std::lround(share * 256.0));
  const int levels[2] = {fine, coarse};
  kernels::Level* targets[2] = {&sampler.fine, &sampler.coarse};
  for (int j = 0; j < 2; ++j) {
    const cv::Mat& padded = texture_.padded_level(levels[j]);
    targets[j]->data = padded.data;
    targets[j]->step = static_cast<std::int32_t>(padded.step);
    targets[j]->mask_x = texture_.level(levels[j]).cols - 1;
    targets[j]->mask_y = texture_.level(levels[j]).rows - 1;
    targets[j]->shift = levels[j];
  }
  return sampler;
}

void CameraRenderer::FlatRow(const Camera& camera, int v) noexcept {
  const int width = params_.intrinsics.width_px;
  const double h = camera.position_m.z();
  const double qx = camera.position_m.x() - texture_shift_x_m_;
  const double qy = camera.position_m.y() - texture_shift_y_m_;
  const double per_m_x = 1.0 / texture_.texel_size_x_m();
  const double per_m_y = 1.0 / texture_.texel_size_y_m();
  // Homography from pixel (u, v, 1) to texel (a, b, 1): the ray d meets the plane at
  // t = h / -d_z, so a = (qx d_z - h d_x) / (d_z sx) and b = -(qy d_z - h d_y) / (d_z sy);
  // kTexelOffset is added as kTexelOffset * d_z / d_z.
  const Eigen::Vector3d row = camera.ray0 + static_cast<double>(v) * camera.ray_dv;
  const Eigen::Vector3d wa(-h * per_m_x, 0.0, qx * per_m_x + kTexelOffset);
  const Eigen::Vector3d wb(0.0, h * per_m_y, -qy * per_m_y + kTexelOffset);
  const double a_row = wa.dot(row) * kFractionScale;
  const double a_u = wa.dot(camera.ray_du) * kFractionScale;
  const double b_row = wb.dot(row) * kFractionScale;
  const double b_u = wb.dot(camera.ray_du) * kFractionScale;
  const double w_row = row.z();
  const double w_u = camera.ray_du.z();
  std::int32_t* ra = row_a_.data();
  std::int32_t* rb = row_b_.data();
  if (camera.all_rays_down) {
    kernels::HomographyRow(a_row, a_u, b_row, b_u, w_row, w_u, kMaxFixed, width, ra, rb);
    row_all_hit_ = true;
    return;
  }
  row_all_hit_ = false;
  for (int u = 0; u < width; ++u) {
    const double w = w_row + w_u * u;
    const bool hit = w < -1e-12;
    row_hit_[static_cast<std::size_t>(u)] = hit ? 1 : 0;
    if (!hit) {
      ++stats_.pixels_without_surface;
      ra[u] = rb[u] = 0;
      continue;
    }
    ra[u] = static_cast<std::int32_t>(std::clamp((a_row + a_u * u) / w, 0.0, kMaxFixed));
    rb[u] = static_cast<std::int32_t>(std::clamp((b_row + b_u * u) / w, 0.0, kMaxFixed));
  }
}

void CameraRenderer::TexelOfHit(const Camera&, double x_m, double y_m, int u) noexcept {
  const auto i = static_cast<std::size_t>(u);
  const double a = ((x_m - texture_shift_x_m_) * texels_per_m_x_ + kTexelOffset) * kFractionScale;
  const double b = (-(y_m - texture_shift_y_m_) * texels_per_m_y_ + kTexelOffset) * kFractionScale;
  row_a_[i] = static_cast<std::int32_t>(std::clamp(a, 0.0, kMaxFixed));
  row_b_[i] = static_cast<std::int32_t>(std::clamp(b, 0.0, kMaxFixed));
  row_hit_[i] = 1;
}

void CameraRenderer::TerrainRow(const Camera& camera, int v) noexcept {
  const int width = params_.intrinsics.width_px;
  const HeightFunction& height = *surface_.height_function();
  const Eigen::Vector3d& q = camera.position_m;
  const Eigen::Vector3d row = camera.ray0 + static_cast<double>(v) * camera.ray_dv;
  row_all_hit_ = true;
  auto solve_alone = [&](int u, double guess) {
    const Eigen::Vector3d d = row + static_cast<double>(u) * camera.ray_du;
    double x = 0.0;
    double y = 0.0;
    int iterations = 0;
    const bool hit = TerrainHit(camera, d, &guess, &x, &y, &iterations);
    stats_.ray_iterations += iterations;
    stats_.max_ray_iterations = std::max(stats_.max_ray_iterations, iterations);
    row_t_[static_cast<std::size_t>(u)] = guess;
    if (!hit) {
      row_hit_[static_cast<std::size_t>(u)] = 0;
      row_all_hit_ = false;
      ++stats_.pixels_without_surface;
      return;
    }
    TexelOfHit(camera, x, y, u);
  };
  if (!camera.monotone || v < 2) {
    // Each pixel on its own, starting from its left neighbour's hit.
    double guess = v == 0 ? q.z() : previous_t_[0];
    for (int u = 0; u < width; ++u) {
      solve_alone(u, guess);
      guess = row_t_[static_cast<std::size_t>(u)];
    }
  } else {
    // Predict each ray's parameter from the two rows above, evaluate the terrain at all the
    // predicted points at once, and take one Newton step; a pixel whose step is not provably
    // within kTerrainTolerance_m, or leaves the terrain's height band, is solved on its own.
    const Eigen::Vector3d& du = camera.ray_du;
    const kernels::RayRow ray{q.x(),   q.y(),  q.z(),  row.x(), row.y(),
                              row.z(), du.x(), du.y(), du.z()};
    kernels::PredictTerrainRow(ray, previous_t_.data(), previous2_t_.data(), width, row_t_.data(),
                               row_x_.data(), row_y_.data());
    height.EvaluateMany(row_x_.data(), row_y_.data(), width, row_h_.data(), row_hx_.data(),
                        row_hy_.data());
    stats_.ray_iterations += width;
    // Newton's error after one step is |f''| / (2 |f'|) e^2 with |f''| <= curvature |d_xy|^2:
    // accepted when 0.5 curvature |d_xy|^2 step^2 < tolerance |f'|.
    kernels::NewtonRow newton;
    newton.half_curvature = 0.5 * height.MaxCurvature();
    newton.tolerance = kTerrainTolerance_m;
    newton.top = q.z() - height.MaxHeight();
    newton.bottom = q.z() - height.MinHeight();
    newton.a0 = ((q.x() - texture_shift_x_m_) * texels_per_m_x_ + kTexelOffset) * kFractionScale;
    newton.b0 = (-(q.y() - texture_shift_y_m_) * texels_per_m_y_ + kTexelOffset) * kFractionScale;
    newton.a_per_m = texels_per_m_x_ * kFractionScale;
    newton.b_per_m = -texels_per_m_y_ * kFractionScale;
    newton.max = kMaxFixed;
    kernels::NewtonTerrainRow(ray, newton, row_h_.data(), row_hx_.data(), row_hy_.data(), width,
                              row_t_.data(), row_a_.data(), row_b_.data(), row_hit_.data());
    for (int u = 0; u < width; ++u) {
      const auto i = static_cast<std::size_t>(u);
      if (row_hit_[i] == 0) solve_alone(u, row_t_[i]);
    }
  }
  previous2_t_.swap(previous_t_);
  previous_t_ = row_t_;
}

void CameraRenderer::SampleRow(const Sampler& sampler) noexcept {
  const int width = params_.intrinsics.width_px;
  std::uint32_t* out = row_value_.data();
  kernels::SampleRow(sampler.fine, sampler.coarse, sampler.coarse_weight, row_a_.data(),
                     row_b_.data(), width, out);
  if (row_all_hit_) return;
  for (int u = 0; u < width; ++u) {
    if (row_hit_[static_cast<std::size_t>(u)] == 0) out[u] = 0;
  }
}

void CameraRenderer::Render(const VehiclePose& pose, double t_s, cv::Mat& image) noexcept {
  Render(pose, pose, t_s, image);
}

void CameraRenderer::Render(const VehiclePose& exposure_start, const VehiclePose& exposure_end,
                            double t_s, cv::Mat& image) noexcept {
  const int width = params_.intrinsics.width_px;
  const int height = params_.intrinsics.height_px;
  image.create(height, width, CV_8UC1);
  const int samples = params_.exposure_s > 0.0 ? params_.motion_blur_samples : 1;
  // One sharp sub-frame goes straight to the image; otherwise through the accumulator.
  const bool direct = samples == 1 && blur_kernel_.empty();
  if (!direct) std::fill(accumulator_.begin(), accumulator_.end(), 0U);
  stats_ = FrameStats{};
  for (int i = 0; i < samples; ++i) {
    // Sub-frames at the centres of equal parts of the exposure [t - exposure, t].
    const double fraction = samples == 1 ? 1.0 : (i + 0.5) / samples;
    const double t = t_s - params_.exposure_s * (1.0 - fraction);
    const VehiclePose pose = samples == 1
                                 ? exposure_end
                                 : VehiclePose::Interpolate(exposure_start, exposure_end, fraction);
    const Camera camera = CameraAt(pose, t);
    stats_.terrain_monotone = stats_.terrain_monotone && camera.monotone;
    // The texture repeats: whole periods off the camera position keep the numbers small.
    const double px = texture_.period_x_m();
    const double py = texture_.period_y_m();
    texture_shift_x_m_ = std::floor(camera.position_m.x() / px) * px;
    texture_shift_y_m_ = std::floor(camera.position_m.y() / py) * py;
    texels_per_m_x_ = 1.0 / texture_.texel_size_x_m();
    texels_per_m_y_ = 1.0 / texture_.texel_size_y_m();
    Sampler sampler;
    if (camera.inside_surface) {
      stats_.pixels_without_surface += static_cast<std::int64_t>(width) * height;
    } else {
      const double lod = ChooseLod(camera);
      stats_.lod += lod / samples;
      sampler = MakeSampler(lod);
    }
    for (int v = 0; v < height; ++v) {
      if (camera.inside_surface) {
        std::fill(row_value_.begin(), row_value_.end(), 0U);
      } else {
        if (surface_.is_flat()) {
          FlatRow(camera, v);
        } else {
          TerrainRow(camera, v);
        }
        SampleRow(sampler);
      }
      if (direct) {
        Expose(row_value_.data(), image.ptr<std::uint8_t>(v));
      } else {
        std::uint32_t* acc =
            accumulator_.data() + static_cast<std::size_t>(v) * static_cast<std::size_t>(width);
        for (int u = 0; u < width; ++u) acc[u] += row_value_[static_cast<std::size_t>(u)];
      }
    }
  }
  if (direct) return;
  if (!blur_kernel_.empty()) Blur();
  const auto count = static_cast<std::uint32_t>(samples);
  for (int v = 0; v < height; ++v) {
    const std::uint32_t* acc =
        accumulator_.data() + static_cast<std::size_t>(v) * static_cast<std::size_t>(width);
    for (int u = 0; u < width; ++u)
      row_value_[static_cast<std::size_t>(u)] = (acc[u] + count / 2) / count;
    Expose(row_value_.data(), image.ptr<std::uint8_t>(v));
  }
}

void CameraRenderer::Blur() noexcept {
  // Separable Gaussian, borders replicated, on the accumulator (optics act before the sensor),
  // into buffers taken at construction (cv::GaussianBlur would allocate its own every frame).
  const int width = params_.intrinsics.width_px;
  const int height = params_.intrinsics.height_px;
  const int radius = static_cast<int>(blur_kernel_.size() / 2);
  auto at = [width](int x, int y) {
    return static_cast<std::size_t>(y) * static_cast<std::size_t>(width) +
           static_cast<std::size_t>(x);
  };
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      std::uint64_t sum = 0;
      for (int i = -radius; i <= radius; ++i) {
        const int xs = std::clamp(x + i, 0, width - 1);
        sum += static_cast<std::uint64_t>(accumulator_[at(xs, y)]) *
               static_cast<std::uint64_t>(blur_kernel_[static_cast<std::size_t>(i + radius)]);
      }
      blur_buffer_[at(x, y)] = static_cast<std::uint32_t>((sum + 32768) >> 16);
    }
  }
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      std::uint64_t sum = 0;
      for (int i = -radius; i <= radius; ++i) {
        const int ys = std::clamp(y + i, 0, height - 1);
        sum += static_cast<std::uint64_t>(blur_buffer_[at(x, ys)]) *
               static_cast<std::uint64_t>(blur_kernel_[static_cast<std::size_t>(i + radius)]);
      }
      accumulator_[at(x, y)] = static_cast<std::uint32_t>((sum + 32768) >> 16);
    }
  }
}

void CameraRenderer::Expose(const std::uint32_t* values, std::uint8_t* out) noexcept {
  // gain in 1/1024, offset in 1/256 gray; noise: a centred sum of four random bytes, scaled to
  // noise_stddev, in 1/256 gray after >> 8.
  const auto gain_q10 = static_cast<std::int32_t>(std::lround(params_.gain * 1024.0));
  const auto offset_q8 = static_cast<std::int32_t>(std::lround(params_.offset * 256.0));
  const auto noise_q8 =
      static_cast<std::int32_t>(std::lround(params_.noise_stddev / kByteSumStddev * 65536.0));
  kernels::NoiseState noise;
  std::memcpy(noise.s, noise_state_, sizeof(noise_state_));
  kernels::ExposeRow(values, params_.intrinsics.width_px, gain_q10, offset_q8, noise_q8, &noise,
                     out);
  std::memcpy(noise_state_, noise.s, sizeof(noise_state_));
}

std::optional<Eigen::Vector2d> CameraRenderer::ProjectWorldPoint(
    const VehiclePose& pose, const Eigen::Vector3d& world_m) const noexcept {
  const Eigen::Matrix3d camera_to_world = pose.body_to_world * CameraToBody();
  const Eigen::Vector3d centre = pose.position_m + pose.body_to_world * params_.mount_position_m;
  const Eigen::Vector3d in_camera = camera_to_world.transpose() * (world_m - centre);
  if (in_camera.z() <= 0.0) return std::nullopt;
  return params_.intrinsics.Project(in_camera);
}

CameraRenderer::NoiseState CameraRenderer::SaveNoise() const noexcept {
  NoiseState saved;
  std::memcpy(saved.s, noise_state_, sizeof(noise_state_));
  return saved;
}

void CameraRenderer::RestoreNoise(const NoiseState& saved) noexcept {
  std::memcpy(noise_state_, saved.s, sizeof(noise_state_));
}

}  // namespace flowindi::simulation
