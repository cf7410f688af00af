#include "flowindi/runtime/qos.h"

#include <stdexcept>

#include <gtest/gtest.h>

namespace flowindi::runtime {
namespace {

namespace dds = eprosima::fastdds::dds;

struct Expected {
  std::string_view topic;
  bool reliable;
  bool transient_local;
  std::int32_t depth;
  bool has_deadline;
};

// DESIGN.md §6, row by row.
constexpr Expected kTable[] = {
    {topic::kCameraBottomImage, false, false, 1, false},
    {topic::kImu, false, false, 8, false},
    {topic::kVehicleStatus, true, true, 1, false},
    {topic::kFlowRaw, false, false, 4, false},
    {topic::kFlowState, false, false, 4, false},
    {topic::kControlSetpoint, true, true, 1, false},
    {topic::kControlCommand, true, false, 1, true},
    {topic::kControlTelemetry, false, false, 8, false},
    {topic::kSimTruth, true, false, 64, false},
    {topic::kSimClock, true, false, 8, false},
};

TEST(QosPresets, MatchTheTopicTableOfTheDesign) {
  for (const Expected& row : kTable) {
    SCOPED_TRACE(std::string(row.topic));
    const QosSettings s = SettingsOf(FindTopic(row.topic)->qos);
    EXPECT_EQ(s.reliable, row.reliable);
    EXPECT_EQ(s.transient_local, row.transient_local);
    EXPECT_EQ(s.history_depth, row.depth);
    EXPECT_EQ(s.deadline_s > 0.0, row.has_deadline);
    EXPECT_EQ(s.data_sharing, row.topic == topic::kCameraBottomImage);
  }
}

TEST(QosPresets, SetpointsHaveOneOwnerAndTheBackupIsWeaker) {
  // GIVEN the setpoint preset, and the backup console's override of its strength
  const QosSettings primary = SettingsOf(QosPreset::kSetpoint);
  QosOverrides backup_override;
  backup_override.ownership_strength = kBackupConsoleStrength;
  const QosSettings backup = WithOverrides(primary, backup_override);
  // WHEN applied to a writer and a reader
  dds::DataWriterQos primary_writer;
  dds::DataWriterQos backup_writer;
  dds::DataReaderQos reader;
  ApplyQos(primary, &primary_writer);
  ApplyQos(backup, &backup_writer);
  ApplyQos(primary, &reader);
  // THEN both ends are exclusive, the backup weaker than the primary, and a dead console's
  // ownership lapses after a 1 s lease, asserted four times a lease
  EXPECT_EQ(primary_writer.ownership().kind, dds::EXCLUSIVE_OWNERSHIP_QOS);
  EXPECT_EQ(reader.ownership().kind, dds::EXCLUSIVE_OWNERSHIP_QOS);
  EXPECT_EQ(primary_writer.ownership_strength().value,
            static_cast<std::uint32_t>(kPrimaryConsoleStrength));
  EXPECT_EQ(backup_writer.ownership_strength().value,
            static_cast<std::uint32_t>(kBackupConsoleStrength));
  EXPECT_LT(kBackupConsoleStrength, kPrimaryConsoleStrength);
  EXPECT_EQ(primary_writer.liveliness().kind, dds::AUTOMATIC_LIVELINESS_QOS);
  EXPECT_EQ(primary_writer.liveliness().lease_duration.to_ns(), 1'000'000'000);
  EXPECT_EQ(reader.liveliness().lease_duration.to_ns(), 1'000'000'000);
  EXPECT_EQ(primary_writer.liveliness().announcement_period.to_ns(), 250'000'000);
  // AND every other topic keeps shared ownership
  dds::DataReaderQos command_reader;
  ApplyQos(SettingsOf(QosPreset::kCommand), &command_reader);
  EXPECT_EQ(command_reader.ownership().kind, dds::SHARED_OWNERSHIP_QOS);
  // AND a negative strength is refused
  QosOverrides negative;
  negative.ownership_strength = -1;
  EXPECT_THROW(WithOverrides(primary, negative), std::invalid_argument);
}

TEST(QosPresets, BecomeFastDdsWriterAndReaderQos) {
  // GIVEN the command preset WHEN applied to DDS QoS objects THEN every policy is set
  const QosSettings command = SettingsOf(QosPreset::kCommand);
  dds::DataWriterQos writer;
  ApplyQos(command, &writer);
  EXPECT_EQ(writer.reliability().kind, dds::RELIABLE_RELIABILITY_QOS);
  EXPECT_EQ(writer.durability().kind, dds::VOLATILE_DURABILITY_QOS);
  EXPECT_EQ(writer.history().kind, dds::KEEP_LAST_HISTORY_QOS);
  // the writer keeps sent commands for repair; a reader keeps only the latest
  EXPECT_EQ(writer.history().depth, command.writer_history_depth);
  EXPECT_EQ(writer.resource_limits().max_samples, command.writer_history_depth);
  EXPECT_NEAR(static_cast<double>(writer.deadline().period.to_ns()) * 1e-9, command.deadline_s,
              1e-9);
  EXPECT_NEAR(
      static_cast<double>(writer.reliable_writer_qos().times.heartbeatPeriod.to_ns()) * 1e-9,
      command.heartbeat_period_s, 1e-9);

  dds::DataReaderQos command_reader;
  ApplyQos(command, &command_reader);
  EXPECT_EQ(command_reader.history().depth, 1);

  // a durable writer's history is what a late joiner receives: the setpoint keeps only the latest
  dds::DataWriterQos setpoint_writer;
  ApplyQos(SettingsOf(QosPreset::kSetpoint), &setpoint_writer);
  EXPECT_EQ(setpoint_writer.history().depth, 1);

  dds::DataReaderQos reader;
  ApplyQos(SettingsOf(QosPreset::kSetpoint), &reader);
  EXPECT_EQ(reader.reliability().kind, dds::RELIABLE_RELIABILITY_QOS);
  EXPECT_EQ(reader.durability().kind, dds::TRANSIENT_LOCAL_DURABILITY_QOS);
  EXPECT_EQ(reader.deadline().period, eprosima::fastrtps::c_TimeInfinite);

  dds::DataReaderQos frames;
  ApplyQos(SettingsOf(QosPreset::kCameraFrame), &frames);
  EXPECT_EQ(frames.reliability().kind, dds::BEST_EFFORT_RELIABILITY_QOS);
  EXPECT_EQ(frames.history().depth, 1);
}

TEST(QosPresets, OverridesChangeOnlyWhatTheyName) {
  const QosSettings base = SettingsOf(QosPreset::kCommand);
  QosOverrides overrides;
  overrides.deadline_s = 0.25;
  const QosSettings changed = WithOverrides(base, overrides);
  EXPECT_DOUBLE_EQ(changed.deadline_s, 0.25);
  EXPECT_EQ(changed.history_depth, base.history_depth);
  EXPECT_EQ(changed.reliable, base.reliable);

  QosOverrides bad_depth;
  bad_depth.history_depth = 0;
  EXPECT_THROW(WithOverrides(base, bad_depth), std::invalid_argument);
  QosOverrides bad_deadline;
  bad_deadline.deadline_s = -1.0;
  EXPECT_THROW(WithOverrides(base, bad_deadline), std::invalid_argument);
}

}  // namespace
}  // namespace flowindi::runtime
