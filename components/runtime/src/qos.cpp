#include "flowindi/runtime/qos.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace flowindi::runtime {
namespace {

namespace dds = eprosima::fastdds::dds;

eprosima::fastrtps::Duration_t ToDuration(double seconds) {
  if (seconds <= 0.0) return eprosima::fastrtps::c_TimeInfinite;
  const double whole = std::floor(seconds);
  return eprosima::fastrtps::Duration_t(static_cast<std::int32_t>(whole),
                                        static_cast<std::uint32_t>((seconds - whole) * 1e9));
}

template <class Qos>
void ApplyCommon(const QosSettings& s, Qos* qos) {
  qos->reliability().kind =
      s.reliable ? dds::RELIABLE_RELIABILITY_QOS : dds::BEST_EFFORT_RELIABILITY_QOS;
  qos->durability().kind =
      s.transient_local ? dds::TRANSIENT_LOCAL_DURABILITY_QOS : dds::VOLATILE_DURABILITY_QOS;
  qos->history().kind = dds::KEEP_LAST_HISTORY_QOS;
  qos->history().depth = s.history_depth;
  qos->deadline().period = ToDuration(s.deadline_s);
  // Samples are bounded by the history depth; keep resource limits consistent with it.
  qos->resource_limits().max_samples_per_instance = s.history_depth;
  qos->resource_limits().max_instances = 1;
  qos->resource_limits().max_samples = s.history_depth;
  // Keep the profile's choice (automatic on one host, off across hosts) only where allowed.
  if (!s.data_sharing) qos->data_sharing().off();
  qos->ownership().kind =
      s.exclusive_ownership ? dds::EXCLUSIVE_OWNERSHIP_QOS : dds::SHARED_OWNERSHIP_QOS;
  qos->liveliness().kind = dds::AUTOMATIC_LIVELINESS_QOS;
  qos->liveliness().lease_duration = ToDuration(s.liveliness_lease_s);
}

}  // namespace

QosSettings SettingsOf(QosPreset preset) {
  QosSettings s;
  switch (preset) {
    case QosPreset::kCameraFrame:
      s.history_depth = 1;
      s.data_sharing = true;
      break;
    case QosPreset::kImu: s.history_depth = 8; break;
    case QosPreset::kStatus:
      s.reliable = true;
      s.transient_local = true;
      s.history_depth = 1;
      break;
    case QosPreset::kFlow: s.history_depth = 4; break;
    case QosPreset::kSetpoint:
      s.reliable = true;
      s.transient_local = true;
      s.history_depth = 1;
      s.exclusive_ownership = true;
      s.ownership_strength = kPrimaryConsoleStrength;
      // A console's liveliness is lost 1 s after its process is; the backup then holds.
      s.liveliness_lease_s = 1.0;
      break;
    case QosPreset::kCommand:
      s.reliable = true;
      s.history_depth = 1;
      s.writer_history_depth = 32;
      s.deadline_s = 0.1;
      s.heartbeat_period_s = 0.05;
      break;
    case QosPreset::kTelemetry: s.history_depth = 8; break;
    case QosPreset::kTruth:
      s.reliable = true;
      s.history_depth = 64;
      s.writer_history_depth = 256;
      s.heartbeat_period_s = 0.02;
      break;
    case QosPreset::kClock:
      s.reliable = true;
      s.history_depth = 8;
      s.writer_history_depth = 256;
      s.heartbeat_period_s = 0.02;
      break;
    case QosPreset::kHealth: s.history_depth = 8; break;
  }
  return s;
}

QosSettings WithOverrides(QosSettings settings, const QosOverrides& overrides) {
  if (overrides.history_depth) {
    if (*overrides.history_depth < 1) {
      throw std::invalid_argument("QoS history depth must be >= 1, got " +
                                  std::to_string(*overrides.history_depth));
    }
    settings.history_depth = *overrides.history_depth;
  }
  if (overrides.deadline_s) {
    if (!(*overrides.deadline_s >= 0.0) || !std::isfinite(*overrides.deadline_s)) {
      throw std::invalid_argument("QoS deadline must be finite and >= 0 s");
    }
    settings.deadline_s = *overrides.deadline_s;
  }
  if (overrides.ownership_strength) {
    if (*overrides.ownership_strength < 0) {
      throw std::invalid_argument("QoS ownership strength must be >= 0");
    }
    settings.ownership_strength = *overrides.ownership_strength;
  }
  return settings;
}

void ApplyQos(const QosSettings& settings, dds::DataWriterQos* qos) {
  if (settings.reliable && !settings.transient_local && settings.writer_history_depth > 0) {
    QosSettings writer = settings;
    writer.history_depth = std::max(settings.history_depth, settings.writer_history_depth);
    ApplyCommon(writer, qos);
  } else {
    ApplyCommon(settings, qos);
  }
  if (settings.reliable) {
    qos->reliable_writer_qos().times.heartbeatPeriod = ToDuration(settings.heartbeat_period_s);
  }
  qos->ownership_strength().value = static_cast<std::uint32_t>(settings.ownership_strength);
  if (settings.liveliness_lease_s > 0.0) {
    // Asserted four times a lease, so one lost announcement does not cost the ownership.
    qos->liveliness().announcement_period = ToDuration(settings.liveliness_lease_s / 4.0);
  }
}

void ApplyQos(const QosSettings& settings, dds::DataReaderQos* qos) {
  ApplyCommon(settings, qos);
}

}  // namespace flowindi::runtime
