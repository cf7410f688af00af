// What the vehicle reported it flies with, kept for the flow states of the frames: the
// attitude of the imu topic and the thrust of vehicle/status, each in a ring of the newest
// samples. For a flow state the controller takes the newest report at or before the frame's
// stamp, no older than a bound: on simulation time the simulator stamps an IMU sample and a
// status at every frame, and sends both before the frame, so that is the frame's own.
// Fixed capacity; Add* and At() allocate nothing.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>

#include "flowindi/controller/types.h"

namespace flowindi::controller {

// The oldest report a flow state takes [ns]: a few IMU periods, under one frame at 90 fps.
inline constexpr std::int64_t kAppliedInputMaxAgeNs = 25'000'000;

class AppliedInputHistory {
 public:
  // An attitude that is not finite or tilted beyond kMaxTiltRad is kept as not known (the
  // model stands in for it); returns false then.
  static constexpr double kMaxTiltRad = 1.5707963267948966;  // [rad] pi/2: upside down beyond
  bool AddAttitude(std::int64_t stamp_ns, double pitch_rad, double roll_rad) noexcept {
    Entry& e = attitude_[attitude_next_++ % kCapacity];
    // Written so that NaN fails.
    const bool usable = std::abs(pitch_rad) <= kMaxTiltRad && std::abs(roll_rad) <= kMaxTiltRad;
    e = {stamp_ns, pitch_rad, roll_rad, usable};
    attitude_newest_ns_ = std::max(attitude_newest_ns_, stamp_ns);
    return usable;
  }
  // A negative thrust means the vehicle does not know it (VehicleStatus.thrust_N = -1).
  // Not finite: kept as not known; returns false then.
  bool AddThrust(std::int64_t stamp_ns, double thrust_N) noexcept {
    Entry& e = thrust_[thrust_next_++ % kCapacity];
    const bool finite = std::isfinite(thrust_N);
    e = {stamp_ns, thrust_N, 0.0, finite && thrust_N >= 0.0};
    thrust_newest_ns_ = std::max(thrust_newest_ns_, stamp_ns);
    return finite;
  }

  // Whether a report stamped at or after stamp_ns has come, of the attitude and of the thrust
  // as asked: then At(stamp_ns) can no longer change (reports come in stamp order).
  bool Covers(std::int64_t stamp_ns, bool attitude, bool thrust) const noexcept {
    return (!attitude || attitude_newest_ns_ >= stamp_ns) &&
           (!thrust || thrust_newest_ns_ >= stamp_ns);
  }

  // The reports for the frame stamped stamp_ns: the newest at or before it and at most
  // max_age_ns older, each marked unknown where there is none.
  AppliedInput At(std::int64_t stamp_ns, std::int64_t max_age_ns) const noexcept {
    AppliedInput out;
    if (const Entry* a = Newest(attitude_, attitude_next_, stamp_ns, max_age_ns)) {
      out.pitch_rad = a->first;
      out.roll_rad = a->second;
      out.attitude_known = true;
    }
    if (const Entry* t = Newest(thrust_, thrust_next_, stamp_ns, max_age_ns)) {
      out.thrust_N = t->first;
      out.thrust_known = true;
    }
    return out;
  }

 private:
  static constexpr std::size_t kCapacity = 64;  // 140 ms of a 450 Hz IMU
  struct Entry {
    std::int64_t stamp_ns = 0;
    double first = 0.0;
    double second = 0.0;
    bool known = false;
  };

  static const Entry* Newest(const std::array<Entry, kCapacity>& ring, std::size_t next,
                             std::int64_t stamp_ns, std::int64_t max_age_ns) noexcept {
    const Entry* best = nullptr;
    const std::size_t count = next < kCapacity ? next : kCapacity;
    for (std::size_t i = 0; i < count; ++i) {
      const Entry& e = ring[i];
      if (e.stamp_ns > stamp_ns || stamp_ns - e.stamp_ns > max_age_ns) continue;
      if (best == nullptr || e.stamp_ns > best->stamp_ns) best = &e;
    }
    return best != nullptr && best->known ? best : nullptr;
  }

  std::array<Entry, kCapacity> attitude_{};
  std::array<Entry, kCapacity> thrust_{};
  std::size_t attitude_next_ = 0;
  std::size_t thrust_next_ = 0;
  std::int64_t attitude_newest_ns_ = std::numeric_limits<std::int64_t>::min();
  std::int64_t thrust_newest_ns_ = std::numeric_limits<std::int64_t>::min();
};

}  // namespace flowindi::controller
