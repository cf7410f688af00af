// QoS presets of DESIGN.md §6, as plain values and as Fast DDS QoS objects.
#pragma once

#include <cstdint>
#include <optional>

#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>

#include "flowindi/runtime/topics.h"

namespace flowindi::runtime {

struct QosSettings {
  bool reliable = false;
  bool transient_local = false;
  std::int32_t history_depth = 1;  // KEEP_LAST depth
  // Reliable volatile writers: how many sent samples stay available for repair (0: history_depth).
  // A reader that wants only the latest keeps history_depth 1, but a packet lost on its way must
  // still be repairable after a heartbeat; in lockstep a writer can publish dozens of samples
  // within one heartbeat period, and a writer history of 1 would turn that loss into a gap.
  std::int32_t writer_history_depth = 0;
  double deadline_s = 0.0;          // 0: no deadline
  double heartbeat_period_s = 0.1;  // reliable writers: how soon a lost sample is repaired
  // Zero-copy data-sharing where the profile allows it (one host). Only for the camera frame:
  // a data-sharing writer killed while it holds its pool's interprocess lock makes Fast DDS 2.9
  // abort its readers ("Interprocess mutex timeout ... owner died"), so the topics that carry
  // commands and state, where one crash must not spread, go through the transports instead.
  bool data_sharing = false;
  // Exclusive ownership (control/setpoint, one operator at a time): a reader takes the samples
  // of the strongest live writer only, and the next one's once that writer's liveliness is lost
  // or it is gone. Never a comparison of the samples' stamps.
  bool exclusive_ownership = false;
  std::int32_t ownership_strength = 0;  // writers: the higher, the stronger
  double liveliness_lease_s = 0.0;      // automatic liveliness lease; 0: infinite
};

// control/setpoint: the primary console's ownership strength and the backup's, lower.
inline constexpr std::int32_t kPrimaryConsoleStrength = 100;
inline constexpr std::int32_t kBackupConsoleStrength = 50;

// control/setpoint, on simulation time: how many setpoints a console keeps and a controller
// reads. A scripted mission sends its scheduled setpoints ahead, several at once, and a
// controller that matches after them must still get every one, in order.
inline constexpr std::int32_t kScheduledSetpointHistory = 16;

// What a node may change of a preset for one endpoint (e.g. the hal's longer command deadline).
struct QosOverrides {
  std::optional<std::int32_t> history_depth;
  std::optional<double> deadline_s;
  std::optional<std::int32_t> ownership_strength;
};

QosSettings SettingsOf(QosPreset preset);
QosSettings WithOverrides(QosSettings settings, const QosOverrides& overrides);

// Apply on top of a QoS taken from the participant's XML profile, so transport choices made
// there (data-sharing on or off) survive.
void ApplyQos(const QosSettings& settings, eprosima::fastdds::dds::DataWriterQos* qos);
void ApplyQos(const QosSettings& settings, eprosima::fastdds::dds::DataReaderQos* qos);

}  // namespace flowindi::runtime
