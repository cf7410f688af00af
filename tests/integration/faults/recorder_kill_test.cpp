// Fault campaign (issue 19): the recorder killed with SIGKILL in the middle of a recording, with
// every topic flowing at the default rates from a publisher process. The log on disk must read
// back to its last complete record: the header, every record before the cut intact (their CRCs
// check), at most one problem, and that one the torn record at the very end of the file.
#include <csignal>
#include <filesystem>
#include <set>
#include <string>
#include <thread>

#include <gtest/gtest.h>

#include "flowindi/ground_station/log_file.h"
#include "flowindi/runtime/launch.h"
#include "flowindi/runtime/process.h"
#include "test_support.h"

namespace gs = flowindi::ground_station;
using flowindi::testing::Binary;

namespace {

TEST(RecorderKilled, TheLogReadsBackToItsLastCompleteRecord) {
  flowindi::testing::TempDir dir("faults_recorder");
  const std::string log = dir.path() + "/cut.flog";
  const std::string vehicle = flowindi::testing::UniqueVehicle("faultrec");
  const std::string domain = std::to_string(flowindi::testing::UniqueDomain());
  const std::set<std::string> shm_before = flowindi::runtime::FastDdsShmFiles();
  flowindi::testing::ShmWatch shm_watch(flowindi::testing::CommandLineContains(vehicle));
  // GIVEN a recorder process and a publisher of every topic at the default rates for 6 s
  flowindi::runtime::ProcessSpec recorder_spec;
  recorder_spec.executable = Binary("flowindi_recorder");
  recorder_spec.args = {"--vehicle", vehicle, "--domain",    domain,
                        "--output",  log,     "--log-level", "warn"};
  flowindi::runtime::Subprocess recorder(recorder_spec);
  flowindi::runtime::ProcessSpec traffic_spec;
  traffic_spec.executable = Binary("flowindi_gs_traffic");
  traffic_spec.args = {"--vehicle",  vehicle, "--domain",    domain,
                       "--duration", "6",     "--log-level", "warn"};
  flowindi::runtime::Subprocess traffic(traffic_spec);
  // WHEN the recorder is killed 3 s into the traffic, with no chance to flush or close
  std::this_thread::sleep_for(std::chrono::seconds(3));
  ASSERT_TRUE(recorder.Running());
  recorder.Signal(SIGKILL);
  const auto status = recorder.Wait(std::chrono::seconds(10));
  ASSERT_TRUE(status.has_value());
  EXPECT_EQ(*status, 128 + SIGKILL);
  traffic.Wait(std::chrono::seconds(30));

  // THEN the log opens, its header is intact, and the records written before the cut are read
  gs::LogReader reader(log);
  EXPECT_TRUE(reader.header_ok());
  std::uint64_t records = 0;
  std::uint64_t last_offset = 0;
  flowindi::log::LogRecord record;
  while (reader.Next(&record, &last_offset)) ++records;
  // The recorder flushes every 0.5 s: at least the first 2 s of traffic (hundreds of IMU and
  // flow samples) are on disk.
  EXPECT_GT(records, 500u) << "records read: " << records;
  // AND the only damage is the record torn at the end of the file, nothing before it
  ASSERT_LE(reader.problems().size(), 1u) << gs::Describe(reader.problems().front());
  if (!reader.problems().empty()) {
    const gs::LogProblem& tail = reader.problems().front();
    EXPECT_GT(tail.offset, last_offset) << gs::Describe(tail);
    EXPECT_EQ(tail.offset + tail.skipped_bytes, reader.file_size()) << gs::Describe(tail);
  }
  // AND the shared memory the killed recorder left is what this test removes, nothing else
  flowindi::testing::RemoveShmLeftBy(shm_watch, shm_before);
  std::printf("recorder killed after 3 s: %llu records read back, %zu problem(s), %llu bytes\n",
              static_cast<unsigned long long>(records), reader.problems().size(),
              static_cast<unsigned long long>(reader.file_size()));
}

}  // namespace
