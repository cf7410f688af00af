// Why an optical-flow sample may not be used: the vocabulary shared by the vision core (which
// produces flow per frame) and the estimator core (which filters it). The values are those of
// the FLOW_INVALID_* constants of idl/flowindi_msgs/msg/FlowRaw.idl; the nodes check that at
// compile time, so the cores stay free of generated code.
#pragma once

#include <cstdint>
#include <string_view>

namespace flowindi::estimator {

enum class FlowStatus : std::uint8_t {
  kValid = 0,         // the flow may be used
  kFirstFrame = 1,    // no previous frame to track from (or a filter warming up)
  kLowTexture = 2,    // too few corners, or too little contrast to find any
  kTrackingLost = 3,  // too few corners survived tracking
  kBadTiming = 4,     // frame interval non-positive or too long
  kBadImage = 5,      // empty, malformed, black or saturated frame
  kDivergence = 6,    // too few corner pairs for the size divergence
  kStale = 7,         // (estimator) no valid input for longer than the timeout
  kOutlier = 8,       // (estimator) divergence rejected by the gate
  kNoRotation = 9,    // derotation required, but the IMU does not cover the frame interval
};

inline constexpr std::uint8_t kFlowStatusCount = 10;

// The largest optical flow any stage takes as a measurement [rad/s]: at 90 frames/s and a focal
// length of about 300 px, 100 rad/s moves a corner some 330 px a frame, more than the whole
// 240 px image, so no tracker measures it. A larger value (finite or not) is a broken sample:
// counted and refused, never filtered or flown on.
inline constexpr double kMaxPlausibleFlowRadps = 100.0;
// The largest flow rate y-dot the controller takes [rad/s^2]: the full plausible range above
// crossed in a hundredth of a second.
inline constexpr double kMaxPlausibleFlowRateRadps2 = 1e4;

inline std::string_view FlowStatusName(FlowStatus status) noexcept {
  switch (status) {
    case FlowStatus::kValid: return "valid";
    case FlowStatus::kFirstFrame: return "first_frame";
    case FlowStatus::kLowTexture: return "low_texture";
    case FlowStatus::kTrackingLost: return "tracking_lost";
    case FlowStatus::kBadTiming: return "bad_timing";
    case FlowStatus::kBadImage: return "bad_image";
    case FlowStatus::kDivergence: return "divergence";
    case FlowStatus::kStale: return "stale";
    case FlowStatus::kOutlier: return "outlier";
    case FlowStatus::kNoRotation: return "no_rotation";
  }
  return "unknown";
}

}  // namespace flowindi::estimator
