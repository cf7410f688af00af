#include "flowindi/runtime/process.h"

#include <sched.h>
#include <signal.h>

#include <atomic>
#include <mutex>
#include <stdexcept>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "test_support.h"

namespace flowindi::runtime {
namespace {

TEST(Subprocess, CapturesEachLineAndTheExitStatus) {
  std::mutex mutex;
  std::vector<std::string> out;
  std::vector<std::string> err;
  int status = -1;
  {
    Subprocess process({"/bin/sh", {"-c", "echo one; echo two; echo bad >&2; exit 3"}, {}, "", {}},
                       [&](const std::string& line, bool is_stderr) {
                         std::lock_guard<std::mutex> lock(mutex);
                         (is_stderr ? err : out).push_back(line);
                       });
    status = process.Wait();
  }
  EXPECT_EQ(status, 3);
  EXPECT_EQ(out, (std::vector<std::string>{"one", "two"}));
  EXPECT_EQ(err, (std::vector<std::string>{"bad"}));
}

TEST(Subprocess, StopEndsTheWholeProcessGroupEvenIfSigtermIsIgnored) {
  // GIVEN a child that ignores SIGTERM and has a grandchild
  std::atomic<bool> ready{false};
  Subprocess process({"/bin/sh", {"-c", "trap '' TERM; sleep 30 & echo ready; wait"}, {}, "", {}},
                     [&](const std::string& line, bool) { ready = ready || line == "ready"; });
  for (int i = 0; i < 500 && !ready; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_TRUE(ready);
  ASSERT_TRUE(process.Running());
  // WHEN stopped with a short grace
  const int status = process.Stop(std::chrono::milliseconds(200));
  // THEN it was killed and nothing of its group is left
  EXPECT_EQ(status, 128 + SIGKILL);
  EXPECT_FALSE(process.Running());
  // The killed grandchild is reaped by init; give it a moment to go.
  bool group_gone = false;
  for (int i = 0; i < 200 && !group_gone; ++i) {
    group_gone = kill(-process.pid(), 0) != 0;
    if (!group_gone) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_TRUE(group_gone);
}

TEST(Subprocess, WaitTimesOutWithoutKilling) {
  Subprocess process({"/bin/sleep", {"5"}, {}, "", {}}, [](const std::string&, bool) {});
  EXPECT_FALSE(process.Wait(std::chrono::milliseconds(50)).has_value());
  EXPECT_TRUE(process.Running());
  EXPECT_EQ(process.Stop(), 128 + SIGTERM);
}

TEST(Subprocess, AnExecutableThatDoesNotExistIsAnErrorAtStart) {
  EXPECT_THROW(Subprocess({"/nonexistent/flowindi_binary", {}, {}, "", {}}), std::runtime_error);
}

TEST(Subprocess, PassesEnvironmentAndWorkingDirectory) {
  flowindi::testing::TempDir dir;
  std::string line;
  {
    Subprocess process(
        {"/bin/sh", {"-c", "echo \"$FLOWINDI_X $(pwd)\""}, {{"FLOWINDI_X", "42"}}, dir.path(), {}},
        [&](const std::string& l, bool) { line = l; });
    EXPECT_EQ(process.Wait(), 0);
  }
  EXPECT_EQ(line, "42 " + dir.path());
}

TEST(Subprocess, RunsOnTheCpusItIsGiven) {
  // GIVEN the last CPU of this host
  const unsigned last = ConfiguredCpus() - 1;
  std::string allowed;
  {
    Subprocess process(
        {"/bin/sh", {"-c", "grep Cpus_allowed_list /proc/self/status"}, {}, "", {}, {last}},
        [&](const std::string& l, bool) { allowed = l; });
    EXPECT_EQ(process.Wait(), 0);
  }
  // THEN the child (and what it runs) may use that one only
  EXPECT_EQ(allowed, "Cpus_allowed_list:\t" + std::to_string(last));
  // AND a CPU that does not exist is an error at start, not a child on any CPU
  EXPECT_THROW(Subprocess({"/bin/true", {}, {}, "", {}, {CPU_SETSIZE + 1u}}), std::runtime_error);
}

}  // namespace
}  // namespace flowindi::runtime
