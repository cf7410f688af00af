// The hal's three roles, each an interface so the node composes them from config:
//   CameraSource  - frames of the bottom camera, stamped with their capture time
//   ImuSource     - body rates, specific force and attitude of the vehicle
//   AutopilotLink - attitude + thrust setpoints in, vehicle state out
// All quantities are in FlowINDI's frames (DESIGN.md §4: body X forward, Y left, Z up); a link
// converts from its autopilot's own frames. Stamps are on the vehicle's monotonic clock
// (CLOCK_MONOTONIC), the timeline of every sensor stamp on the vehicle.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>
#include <string>

#include <opencv2/core/mat.hpp>

namespace flowindi::hal {

// The vehicle clock [ns]: CLOCK_MONOTONIC, the timeline of V4L2 buffer stamps. Only sources and
// links read it (to stamp what they receive); cores take time as an argument.
std::int64_t MonotonicNowNs();

// ---- camera ---------------------------------------------------------------------------------

struct CameraIntrinsics {
  double fx_px = 307.0;
  double fy_px = 307.0;
  double cx_px = 120.0;
  double cy_px = 120.0;
};

struct FrameInfo {
  std::int64_t capture_stamp_ns = 0;  // [ns] when the frame was exposed (not when it was read)
  std::uint64_t sequence = 0;         // [-] +1 per frame delivered by the source
  double exposure_s = 0.0;            // [s] 0 if unknown
};

enum class ReadStatus {
  kFrame,        // a frame was written
  kEndOfStream,  // a file or sequence has no more frames
  kError,        // the device failed; error() says why
  kInterrupted,  // Interrupt() was called: no more frames
};

class CameraSource {
 public:
  virtual ~CameraSource() = default;
  // From any thread: a Read() waiting for a replayed frame's time returns kInterrupted within
  // 20 ms, and so does every Read() after it (a node shutting down). A V4L2 device's Read()
  // returns with its next frame.
  void Interrupt() noexcept { interrupted_.store(true); }
  // "v4l2 /dev/video0 320x240 UYVY crop 240x240+40+0", for logs.
  virtual std::string Describe() const = 0;
  // Blocks until the next frame; writes it as mono8 into *gray (reallocated only when the size
  // changes, so steady state does not allocate).
  virtual ReadStatus Read(cv::Mat* gray, FrameInfo* info) = 0;
  virtual CameraIntrinsics intrinsics() const = 0;
  virtual const std::string& error() const = 0;

 protected:
  bool interrupted() const noexcept { return interrupted_.load(); }
  // Waits until the vehicle clock reaches stamp_ns; false if interrupted first.
  bool SleepUntil(std::int64_t stamp_ns) const;

 private:
  std::atomic<bool> interrupted_{false};
};

// ---- IMU / attitude -------------------------------------------------------------------------

struct ImuSample {
  std::int64_t stamp_ns = 0;           // [ns] sample time on the vehicle clock
  double gyro_radps[3] = {0, 0, 0};    // [rad/s] body rates p, q, r about body X, Y, Z
  double accel_mps2[3] = {0, 0, 0};    // [m/s^2] specific force in the body frame
  double attitude_rad[3] = {0, 0, 0};  // [rad] roll, pitch, yaw (R = Rz(yaw) Ry(pitch) Rx(roll))
};

class ImuSource {
 public:
  virtual ~ImuSource() = default;
  // Moves the samples completed since the last call into `out` (oldest first, non-blocking);
  // returns how many were written. Samples beyond out.size() wait for the next call.
  virtual std::size_t TakeImu(std::span<ImuSample> out) = 0;
};

// ---- autopilot ------------------------------------------------------------------------------

// Values of STATUS_SOURCE_* in VehicleStatus.idl (cores do not include generated code).
inline constexpr std::uint8_t kStatusSourcePaparazzi = 2;
inline constexpr std::uint8_t kStatusSourcePx4 = 3;

struct AutopilotState {
  bool link_ok = false;  // telemetry younger than the link timeout
  double link_age_s = std::numeric_limits<double>::infinity();  // [s] since the last telemetry
  bool armed = false;   // motors may spin (as the autopilot reports, if it does)
  bool landed = false;  // the autopilot's landed flag (false if unknown)
  double vertical_speed_mps = std::numeric_limits<double>::quiet_NaN();  // [m/s] + up; NaN unknown
  double height_m = std::numeric_limits<double>::quiet_NaN();  // [m] autopilot's height estimate
  double battery_V = 0.0;                                      // [V] 0 if unknown
  double battery_fraction = -1.0;                              // [-] -1 if unknown
};

// An attitude + normalised thrust setpoint, FlowINDI frame: + pitch tilts thrust to +X, + roll
// to -Y (DESIGN.md §4).
struct AttitudeThrustSetpoint {
  double pitch_rad = 0.0;
  double roll_rad = 0.0;
  double thrust_normalized = 0.0;  // [-] [0, 1]
};

struct LinkCounters {
  std::uint64_t sent = 0;            // setpoint/command messages sent
  std::uint64_t send_errors = 0;     // messages the transport refused
  std::uint64_t received = 0;        // telemetry messages decoded
  std::uint64_t receive_errors = 0;  // frames dropped (checksum, length, unknown layout)
  std::uint64_t rejected = 0;        // decoded but not used: NaN, infinite or out-of-range
                                     // values, samples stamped before the last one
};

class AutopilotLink {
 public:
  virtual ~AutopilotLink() = default;
  virtual std::string Describe() const = 0;
  // STATUS_SOURCE_* of VehicleStatus.idl.
  virtual std::uint8_t status_source() const = 0;
  // Processes whatever the autopilot sent since the last call (non-blocking).
  virtual void Poll(std::int64_t now_ns) = 0;
  virtual AutopilotState State(std::int64_t now_ns) const = 0;

  // One call per control tick, depending on who is in control:
  // the controller (or the failsafe) flies the vehicle ...
  virtual bool SendAttitudeThrust(const AttitudeThrustSetpoint& setpoint, std::int64_t now_ns) = 0;
  // ... the motors must stop (touchdown, disarm, failsafe on the ground) ...
  virtual bool SendMotorsOff(std::int64_t now_ns) = 0;
  // ... or nobody here is in control: the autopilot keeps (or returns to) its own mode.
  virtual void Release(std::int64_t now_ns) = 0;

  virtual LinkCounters counters() const = 0;
};

}  // namespace flowindi::hal
