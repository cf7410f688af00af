// The bottom camera: renders what a pinhole camera looking along body -Z sees of a textured
// surface (pose.h fixes the image convention). Flat surfaces are drawn by a homography warp of
// the texture, terrain by intersecting every pixel's ray with the height function; both sample
// the same mip-mapped texture (two pyramid levels chosen from the footprint of the central
// pixel, blended across the top of each octave), so a terrain of zero amplitude renders
// exactly as the flat surface. Then
// brightness (gain, offset), optional defocus blur, exposure (motion) blur over sub-frames,
// and pixel noise (approximately Gaussian, new every frame, from the seed).
//
//   Surface ground = Surface::FlatGround(0.0);
//   Texture texture = Texture::Procedural({}, 42);
//   CameraRenderer camera(CameraParams{}, ground, texture, 7);
//   cv::Mat image;  // CV_8UC1, allocated on first use
//   camera.Render(VehiclePose::FromEuler({0, 0, 1.5}, 0.0, 0.05, 0.0), 0.0, image);
//
// Render() allocates nothing once `image` has the right size (it may wrap external memory,
// e.g. a DDS loan) and throws nothing.
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "flowindi/simulation/pose.h"
#include "flowindi/simulation/surface.h"
#include "flowindi/simulation/texture.h"

namespace flowindi::simulation {

struct CameraIntrinsics {
  int width_px = 240;    // [px] [16, 640]
  int height_px = 240;   // [px] [16, 480]
  double fx_px = 307.0;  // [px] (0, 10000]
  double fy_px = 307.0;  // [px] (0, 10000]
  double cx_px = 119.5;  // [px] principal point; pixel centres are at integer coordinates
  double cy_px = 119.5;  // [px]

  // Pixel of a point given in the optical frame (z > 0 in front of the camera).
  Eigen::Vector2d Project(const Eigen::Vector3d& point_camera) const noexcept {
    return {fx_px * point_camera.x() / point_camera.z() + cx_px,
            fy_px * point_camera.y() / point_camera.z() + cy_px};
  }
};

struct CameraParams {
  CameraIntrinsics intrinsics;
  Eigen::Vector3d mount_position_m = Eigen::Vector3d::Zero();  // [m] optical centre, body frame
  double gain = 1.0;              // [-] [0.05, 20] brightness multiplier
  double offset = 0.0;            // [gray] [-255, 255] added after the gain
  double noise_stddev = 0.0;      // [gray] [0, 50] pixel noise, per pixel and frame
  double defocus_sigma_px = 0.0;  // [px] [0, 10] Gaussian blur of the optics (0: sharp)
  double exposure_s = 0.0;        // [s] [0, 0.1] exposure ending at the frame time
  int motion_blur_samples = 1;    // [-] [1, 64] sub-frames averaged over the exposure
  double lod_bias = 0.0;          // [-] [-2, 4] added to the mip level (+: blurrier)
  // [-] (0, 1] part of each octave of mip level, at its top, where two pyramid levels are
  // blended; below it the finer level alone (1: trilinear everywhere; 0.25: "brilinear", a
  // quarter of the sampling work of a blend in three quarters of the heights).
  double lod_blend_band = 0.25;

  // Throws std::invalid_argument naming the field ("camera.fx_px must be ...").
  void Validate() const;
};

// What the last frame took.
struct FrameStats {
  double lod = 0.0;                         // [-] continuous mip level used
  std::int64_t pixels_without_surface = 0;  // rays that hit nothing (up, or camera inside)
  std::int64_t ray_iterations = 0;          // terrain: height evaluations, all pixels, sub-frames
  int max_ray_iterations = 0;               // terrain: worst pixel
  bool terrain_monotone = true;             // terrain: every ray meets the surface once
};

class CameraRenderer {
 public:
  // Throws std::invalid_argument for invalid params.
  CameraRenderer(const CameraParams& params, Surface surface, Texture texture, std::uint64_t seed);

  // Renders the frame whose exposure ends at t_s, the vehicle still at `pose`.
  void Render(const VehiclePose& pose, double t_s, cv::Mat& image) noexcept;
  // Renders the frame exposed from t_s - exposure_s (vehicle at `exposure_start`) to t_s
  // (vehicle at `exposure_end`): motion blur when motion_blur_samples > 1.
  void Render(const VehiclePose& exposure_start, const VehiclePose& exposure_end, double t_s,
              cv::Mat& image) noexcept;

  // Where a world point appears in the image for the vehicle at `pose`; nullopt behind the
  // camera. (The camera model only: no occlusion test.)
  std::optional<Eigen::Vector2d> ProjectWorldPoint(const VehiclePose& pose,
                                                   const Eigen::Vector3d& world_m) const noexcept;

  // The noise generators' state: after RestoreNoise(saved), a frame rendered again gets the
  // noise it got when `saved` was taken.
  struct NoiseState {
    std::uint64_t s[4][4];
  };
  NoiseState SaveNoise() const noexcept;
  void RestoreNoise(const NoiseState& saved) noexcept;

  const CameraParams& params() const noexcept { return params_; }
  const Surface& surface() const noexcept { return surface_; }
  const Texture& texture() const noexcept { return texture_; }
  const FrameStats& last_frame() const noexcept { return stats_; }

 private:
  struct Camera;
  struct Sampler;

  Camera CameraAt(const VehiclePose& pose, double t_s) const noexcept;
  double ChooseLod(const Camera& camera) const noexcept;
  Sampler MakeSampler(double lod) const noexcept;
  // Fixed-point texel coordinates of image row v into row_a_, row_b_ (row_hit_ marks rays that
  // meet the surface).
  void FlatRow(const Camera& camera, int v) noexcept;
  void TerrainRow(const Camera& camera, int v) noexcept;
  void TexelOfHit(const Camera& camera, double x_m, double y_m, int u) noexcept;
  // Where the ray `direction` from the camera first meets the terrain (surface frame x, y);
  // t_guess: ray parameter to start from, updated to the hit's.
  bool TerrainHit(const Camera& camera, const Eigen::Vector3d& direction, double* t_guess,
                  double* x_m, double* y_m, int* iterations) const noexcept;
  void SampleRow(const Sampler& sampler) noexcept;
  // Gain, offset and noise of a row of pixel values [gray/256] into 8-bit pixels.
  void Expose(const std::uint32_t* values, std::uint8_t* out) noexcept;
  void Blur() noexcept;

  CameraParams params_;
  Surface surface_;
  Texture texture_;
  std::uint64_t noise_state_[4][4];  // four xoshiro256** generators (simd_kernels.h)
  // Per image row.
  std::vector<std::int32_t> row_a_;  // [texel/256] fixed-point texel coordinates, level 0
  std::vector<std::int32_t> row_b_;
  std::vector<std::uint8_t> row_hit_;     // [bool] the ray meets the surface
  bool row_all_hit_ = true;               // every ray of the row meets the surface
  std::vector<std::uint32_t> row_value_;  // [gray/256] sampled texture
  std::vector<double> row_x_;             // terrain: predicted hit points and ray parameters
  std::vector<double> row_y_;
  std::vector<double> row_t_;
  std::vector<double> previous_t_;  // terrain: ray parameters of the last two rows
  std::vector<double> previous2_t_;
  std::vector<double> row_h_;  // terrain: height and slopes at the predicted points
  std::vector<double> row_hx_;
  std::vector<double> row_hy_;
  // Whole frame, for sub-frames and blur.
  std::vector<std::uint32_t> accumulator_;  // [gray/256] sum over sub-frames
  std::vector<std::uint32_t> blur_buffer_;  // defocus blur: horizontal pass
  std::vector<std::int32_t> blur_kernel_;   // defocus blur: weights, sum 2^16
  double texture_shift_x_m_ = 0.0;          // whole texture periods taken off this frame's texels
  double texture_shift_y_m_ = 0.0;
  double texels_per_m_x_ = 0.0;
  double texels_per_m_y_ = 0.0;
  FrameStats stats_;
};

}  // namespace flowindi::simulation
