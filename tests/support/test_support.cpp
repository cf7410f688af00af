#include "test_support.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <mutex>
#include <regex>
#include <sstream>
#include <stdexcept>

#include "flowindi/runtime/launch.h"

namespace flowindi::testing {
namespace {

std::string EnvOr(const char* name, const std::string& fallback) {
  const char* value = std::getenv(name);
  return value != nullptr && *value != '\0' ? std::string(value) : fallback;
}

// Calls `visit` with the pid and /proc/<pid> directory of every process but this one.
void ForEachOtherProcess(const std::function<void(pid_t, const std::filesystem::path&)>& visit) {
  std::error_code error;
  for (const auto& entry : std::filesystem::directory_iterator("/proc", error)) {
    const std::string name = entry.path().filename().string();
    if (name.empty() || !std::all_of(name.begin(), name.end(), ::isdigit)) continue;
    const pid_t pid = std::stoi(name);
    if (pid != getpid()) visit(pid, entry.path());
  }
}

}  // namespace

std::string BinDir() {
  return EnvOr("FLOWINDI_BIN_DIR",
               std::filesystem::read_symlink("/proc/self/exe").parent_path().string());
}

std::string Binary(const std::string& name) {
  return BinDir() + "/" + name;
}

std::string SourceDir() {
  return EnvOr("FLOWINDI_SOURCE_DIR", ".");
}

std::string UniqueVehicle(const std::string& prefix) {
  return prefix + "_" + std::to_string(getpid());
}

unsigned UniqueDomain() {
  return 100u + static_cast<unsigned>(getpid()) % 100u;
}

flowindi::config::NodeOptions TestNodeOptions(const std::string& prefix,
                                              const std::string& profile) {
  flowindi::config::NodeOptions options;
  options.set_vehicle(UniqueVehicle(prefix));
  options.set_domain_id(UniqueDomain());
  options.set_profile(profile);
  options.set_log_level("warn");
  return options;
}

TempDir::TempDir(const std::string& prefix) {
  std::string pattern = (std::filesystem::temp_directory_path() / (prefix + "_XXXXXX")).string();
  if (mkdtemp(pattern.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
  path_ = pattern;
}

TempDir::~TempDir() {
  std::error_code ignored;
  std::filesystem::remove_all(path_, ignored);
}

std::string TempDir::WriteFile(const std::string& name, const std::string& content) const {
  const std::string full = path_ + "/" + name;
  std::ofstream out(full, std::ios::binary);
  out << content;
  return full;
}

CommandResult RunCommand(const std::string& executable, const std::vector<std::string>& args,
                         double timeout_s) {
  CommandResult result;
  std::mutex mutex;
  runtime::ProcessSpec spec;
  spec.executable = executable;
  spec.args = args;
  {
    runtime::Subprocess process(spec, [&](const std::string& line, bool is_stderr) {
      std::lock_guard<std::mutex> lock(mutex);
      (is_stderr ? result.err : result.out).append(line).push_back('\n');
    });
    const std::optional<int> status = process.Wait(std::chrono::duration<double>(timeout_s));
    if (status) {
      result.exit_status = *status;
    } else {
      result.timed_out = true;
      result.exit_status = process.Stop();
    }
  }  // joins the output readers
  return result;
}

std::vector<std::string> FastDdsShmSegments() {
  std::vector<std::string> names;
  std::error_code error;
  for (const auto& entry : std::filesystem::directory_iterator("/dev/shm", error)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("fastrtps_", 0) == 0) names.push_back(name);
  }
  return names;
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

double JsonNumber(const std::string& json, const std::string& key) {
  const std::regex pattern("\"" + key + "\": ?(-?[0-9.eE+-]+)");
  std::smatch match;
  if (!std::regex_search(json, match, pattern)) return std::nan("");
  return std::stod(match[1]);
}

runtime::Subprocess::LineHandler CapturedOutput::Handler() {
  return [this](const std::string& line, bool) {
    std::lock_guard<std::mutex> lock(mutex_);
    text_ += line + "\n";
  };
}

std::string CapturedOutput::Get() {
  std::lock_guard<std::mutex> lock(mutex_);
  return text_;
}

std::vector<pid_t> ProcessesWith(const std::string& marker) {
  std::vector<pid_t> pids;
  const auto has_marker = CommandLineContains(marker);
  // A zombie has an empty command line: only live processes count.
  ForEachOtherProcess([&](pid_t pid, const std::filesystem::path& proc_dir) {
    if (has_marker(proc_dir)) pids.push_back(pid);
  });
  return pids;
}

ShmWatch::ShmWatch(Selector selects) : selects_(std::move(selects)) {
  thread_ = std::thread([this] {
    while (!stop_.load()) {
      Sample();
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  });
}

ShmWatch::~ShmWatch() {
  stop_ = true;
  thread_.join();
}

void ShmWatch::Sample() {
  std::set<std::string> now;
  ForEachOtherProcess([&](pid_t, const std::filesystem::path& proc_dir) {
    if (selects_(proc_dir)) runtime::AddShmFilesOf(proc_dir, &now);
  });
  std::lock_guard<std::mutex> lock(mutex_);
  seen_.insert(now.begin(), now.end());
}

std::set<std::string> ShmWatch::seen() {
  std::lock_guard<std::mutex> lock(mutex_);
  return seen_;
}

ShmWatch::Selector CommandLineContains(const std::string& marker) {
  return [marker](const std::filesystem::path& proc_dir) {
    std::string cmdline = runtime::ReadProcFile(proc_dir / "cmdline");
    std::replace(cmdline.begin(), cmdline.end(), '\0', ' ');
    return cmdline.find(marker) != std::string::npos;
  };
}

std::vector<std::string> RemoveShmLeftBy(ShmWatch& watch, const std::set<std::string>& before) {
  watch.Sample();
  const std::set<std::string> used = watch.seen();
  std::set<std::string> not_ours = before;
  for (const std::string& name : runtime::FastDdsShmFiles()) {
    if (used.count(name) == 0) not_ours.insert(name);
  }
  return runtime::RemoveOrphanedShm(not_ours);
}

void KeepForInspection(const std::vector<std::string>& folders) {
  const char* keep = std::getenv("FLOWINDI_KEEP_REPORT");
  if (keep == nullptr) return;
  for (const std::string& folder : folders) {
    const std::string target =
        std::string(keep) + "/" + std::filesystem::path(folder).filename().string();
    std::filesystem::create_directories(target);
    std::filesystem::copy(folder, target,
                          std::filesystem::copy_options::overwrite_existing |
                              std::filesystem::copy_options::recursive);
  }
}

}  // namespace flowindi::testing
