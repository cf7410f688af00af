// Helpers shared by the tests: locating the project's binaries and data, isolating tests that
// run in parallel on one DDS domain, temporary files.
#pragma once

#include <atomic>
#include <filesystem>
#include <functional>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <sys/types.h>

#include "flowindi/config/node.pb.h"
#include "flowindi/runtime/process.h"

namespace flowindi::testing {

// Directory holding the project's binaries ($FLOWINDI_BIN_DIR, set by ctest).
std::string BinDir();
// A project binary by name, e.g. Binary("flowindi_health").
std::string Binary(const std::string& name);
// Root of the source tree ($FLOWINDI_SOURCE_DIR, set by ctest).
std::string SourceDir();

// A vehicle namespace unique to this test process, so tests running at once never see each
// other's topics: "<prefix>_<pid>".
std::string UniqueVehicle(const std::string& prefix);
// A DDS domain id in [100, 199] derived from the process id.
unsigned UniqueDomain();

// NodeOptions for a test node on the unique vehicle and domain with the given profile.
flowindi::config::NodeOptions TestNodeOptions(const std::string& prefix,
                                              const std::string& profile = "shm_udp");

// A fresh directory under the system temp dir, removed by the destructor.
class TempDir {
 public:
  explicit TempDir(const std::string& prefix = "flowindi_test");
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::string& path() const { return path_; }
  // Writes `content` to path()/name and returns the full path.
  std::string WriteFile(const std::string& name, const std::string& content) const;

 private:
  std::string path_;
};

// Runs a command to completion, capturing its output.
struct CommandResult {
  int exit_status = -1;
  std::string out;
  std::string err;
  bool timed_out = false;
};
CommandResult RunCommand(const std::string& executable, const std::vector<std::string>& args,
                         double timeout_s = 60.0);

// Names of the /dev/shm segments Fast DDS created (fastrtps_*), to check nothing leaks.
std::vector<std::string> FastDdsShmSegments();

// Output of a long-running helper process, kept for a test's checks and failure messages.
class CapturedOutput {
 public:
  // A line handler for runtime::Subprocess that appends each line.
  runtime::Subprocess::LineHandler Handler();
  std::string Get();

 private:
  std::mutex mutex_;
  std::string text_;
};

// Live processes (not this one) whose command line contains `marker`, e.g. a run's unique
// vehicle name.
std::vector<pid_t> ProcessesWith(const std::string& marker);

// Samples, every 50 ms until destroyed, which shared-memory files the selected processes map
// or hold open: the only files a test may be blamed for if they are left behind, when other
// tests run alongside and their files come and go.
class ShmWatch {
 public:
  // True for a live process, given its /proc/<pid> directory, that belongs to the test.
  using Selector = std::function<bool(const std::filesystem::path& proc_dir)>;
  explicit ShmWatch(Selector selects);
  ~ShmWatch();
  ShmWatch(const ShmWatch&) = delete;
  ShmWatch& operator=(const ShmWatch&) = delete;

  void Sample();
  std::set<std::string> seen();

 private:
  Selector selects_;
  std::atomic<bool> stop_{false};
  std::mutex mutex_;
  std::set<std::string> seen_;
  std::thread thread_;
};

// Selects the processes whose command line contains `marker`, e.g. a run's unique vehicle.
ShmWatch::Selector CommandLineContains(const std::string& marker);

// Of the files `watch` saw in use that were not there before (`before`: Fast DDS reuses the
// port files of a domain across runs), removes those no live process uses any more and returns
// their names: what the test's processes left behind.
std::vector<std::string> RemoveShmLeftBy(ShmWatch& watch, const std::set<std::string>& before);

// The whole file (binary), or "" if it cannot be read.
std::string ReadFile(const std::string& path);

// The first number after "key": in a JSON text, with or without a space after the colon (the
// flight report's report.json, a tool's one-line summary), or NaN if there is none.
double JsonNumber(const std::string& json, const std::string& key);

// With FLOWINDI_KEEP_REPORT=<dir> set, copies each folder into <dir>/<its name> so a person can
// look at a test's logs, CSV files and figures afterwards; otherwise does nothing.
void KeepForInspection(const std::vector<std::string>& folders);

}  // namespace flowindi::testing
