#include "flowindi/vision/camera.h"

#include <cmath>

namespace flowindi::vision {

bool CameraIntrinsics::Plausible(int width, int height) const noexcept {
  const bool finite =
      std::isfinite(fx_px) && std::isfinite(fy_px) && std::isfinite(cx_px) && std::isfinite(cy_px);
  return finite && fx_px > 1.0 && fy_px > 1.0 && cx_px > 0.0 && cy_px > 0.0 &&
         cx_px < static_cast<double>(width) && cy_px < static_cast<double>(height);
}

GrayImageView ViewOfFrame(const std::uint8_t* data, std::size_t capacity_bytes, std::uint32_t width,
                          std::uint32_t height, std::uint32_t step, std::uint32_t max_width,
                          std::uint32_t max_height) noexcept {
  GrayImageView view;
  const std::uint64_t bytes = static_cast<std::uint64_t>(step) * height;
  if (data == nullptr || width == 0 || height == 0 || step < width || width > max_width ||
      height > max_height || bytes > capacity_bytes) {
    return view;
  }
  view.data = data;
  view.width = static_cast<int>(width);
  view.height = static_cast<int>(height);
  view.step = static_cast<int>(step);
  return view;
}

}  // namespace flowindi::vision
