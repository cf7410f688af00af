#include "flowindi/runtime/launch.h"

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iomanip>
#include <iostream>
#include <mutex>
#include <optional>
#include <sstream>
#include <stdexcept>

#include <sys/prctl.h>
#include <sys/stat.h>
#include <sys/wait.h>

#include "flowindi/runtime/cli.h"
#include "flowindi/runtime/participant.h"
#include "flowindi/runtime/paths.h"
#include "flowindi/runtime/shutdown.h"

namespace flowindi::runtime {
namespace {

namespace fs = std::filesystem;
using flowindi::config::LaunchFile;
using flowindi::config::LaunchProcess;

std::mutex g_print_mutex;

bool IsFastDdsShmName(const std::string& name) {
  return name.rfind("fastrtps_", 0) == 0 || name.rfind("fast_datasharing_", 0) == 0 ||
         name.rfind("sem.fastrtps_", 0) == 0;
}

std::optional<std::string> FindInPath(const std::string& name) {
  const char* path = std::getenv("PATH");
  if (path == nullptr) return std::nullopt;
  std::stringstream dirs(path);
  std::string dir;
  while (std::getline(dirs, dir, ':')) {
    if (dir.empty()) continue;
    const fs::path candidate = fs::path(dir) / name;
    if (access(candidate.c_str(), X_OK) == 0) return candidate.string();
  }
  return std::nullopt;
}

// Everything under /dev/shm that some process maps or holds open, by file name.
std::set<std::string> ShmFilesInUse() {
  std::set<std::string> in_use;
  std::error_code error;
  for (const auto& proc : fs::directory_iterator("/proc", error)) {
    const std::string pid = proc.path().filename().string();
    if (pid.empty() || !std::all_of(pid.begin(), pid.end(), ::isdigit)) continue;
    AddShmFilesOf(proc.path(), &in_use);
  }
  return in_use;
}

std::string QuoteForDisplay(const std::string& arg) {
  if (!arg.empty() && arg.find_first_of(" \t\"'$") == std::string::npos) return arg;
  std::string out = "'";
  for (const char c : arg) {
    if (c == '\'') {
      out += "'\\''";
    } else {
      out.push_back(c);
    }
  }
  return out + "'";
}

std::string DescribeExit(int status) {
  if (status > 128 && status < 128 + 65) {
    const int signal_number = status - 128;
    const char* name = sigabbrev_np(signal_number);
    return std::string("killed by SIG") + (name != nullptr ? name : std::to_string(signal_number));
  }
  return "exit status " + std::to_string(status);
}

// A binary name next to the launcher, then in PATH; a name with a '/' as it is.
std::optional<std::string> FindExecutable(const std::string& executable) {
  if (executable.empty()) return std::nullopt;
  if (executable.find('/') != std::string::npos) return executable;
  const fs::path beside = fs::path(ExecutableDir()) / executable;
  if (access(beside.c_str(), X_OK) == 0) return beside.string();
  return FindInPath(executable);
}

// Every ${name} in the values replaced, values that refer to others included. Cycles are
// reported, not looped.
std::map<std::string, std::string> ResolveVariableReferences(
    std::map<std::string, std::string> vars, const ConfigLocations& locations) {
  for (int pass = 0;; ++pass) {
    bool changed = false;
    for (auto& [name, value] : vars) {
      if (value.find("${") == std::string::npos) continue;
      try {
        value = SubstituteVariables(value, vars);
      } catch (const std::invalid_argument& e) {
        throw ConfigError(locations.file(), 0, 0, "variable " + name + ": " + e.what());
      }
      changed = true;
    }
    if (!changed) return vars;
    if (pass == 8) {
      throw ConfigError(locations.file(), 0, 0,
                        "variables refer to each other in a cycle (still unresolved after 8 "
                        "passes)");
    }
  }
}

// Runs the launch file's setup command to its end and returns the name=value lines it printed.
// Exit 2: ConfigError with its message (its own "<name>: " prefix taken off); another failure:
// std::runtime_error.
std::vector<std::pair<std::string, std::string>> RunSetup(const std::string& executable,
                                                          const std::vector<std::string>& args,
                                                          double timeout_s) {
  std::mutex mutex;
  std::vector<std::string> out;
  std::vector<std::string> err;
  ProcessSpec spec;
  spec.executable = executable;
  spec.args = args;
  std::optional<int> status;
  {
    Subprocess process(spec, [&](const std::string& line, bool is_stderr) {
      std::lock_guard<std::mutex> lock(mutex);
      (is_stderr ? err : out).push_back(line);
    });
    const auto deadline =
        std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (!(status = process.Wait(std::chrono::milliseconds(50)))) {
      if (ShutdownRequested()) throw std::runtime_error("interrupted during the setup command");
      if (std::chrono::steady_clock::now() >= deadline) {
        process.Stop(std::chrono::seconds(1));
        throw std::runtime_error("the setup command '" + executable + "' did not finish within " +
                                 std::to_string(timeout_s) + " s");
      }
    }
  }  // joins the output readers
  std::string command = executable;
  for (const std::string& a : args) command += " " + QuoteForDisplay(a);
  if (*status != 0) {
    std::string message;
    const std::string own_prefix = fs::path(executable).filename().string() + ": ";
    for (std::string line : err) {
      if (line.rfind(own_prefix, 0) == 0) line.erase(0, own_prefix.size());
      if (!line.empty()) message += (message.empty() ? "" : "; ") + line;
    }
    if (message.empty()) message = "'" + command + "' failed with " + DescribeExit(*status);
    if (*status == kExitUsage) throw ConfigError("", 0, 0, message);
    throw std::runtime_error(message);
  }
  std::vector<std::pair<std::string, std::string>> values;
  for (const std::string& line : out) {
    const std::size_t eq = line.find('=');
    if (eq == std::string::npos || eq == 0) {
      throw std::runtime_error("the setup command '" + command +
                               "' printed a line that is not name=value: '" + line + "'");
    }
    values.emplace_back(line.substr(0, eq), line.substr(eq + 1));
  }
  return values;
}

// A name for one process entry's field, and the error at that field's place in the file.
using FailAt = std::function<ConfigError(const std::string& field, const std::string& message)>;

// Moves each process planned into a container (LaunchProcess.container) into it, as a
// --component argument; a flowindi_container entry that holds nothing then is not run.
void ComposeContainers(const std::vector<std::string>& fields, const FailAt& fail,
                       std::vector<PlannedProcess>* processes) {
  const auto is_container = [](const PlannedProcess& p) {
    return fs::path(p.spec.executable).filename() == "flowindi_container";
  };
  std::vector<bool> keep(processes->size(), true);
  for (std::size_t i = 0; i < processes->size(); ++i) {
    const PlannedProcess& part = (*processes)[i];
    if (part.container.empty()) continue;
    const std::string& field = fields[i];
    const auto host = std::find_if(processes->begin(), processes->end(), [&](const auto& p) {
      return p.name == part.container;
    });
    if (host == processes->end() || !is_container(*host)) {
      throw fail(field + ".container", "no flowindi_container process '" + part.container +
                                           "' in this run to hold '" + part.name + "'");
    }
    const auto same = [&](bool equal, const std::string& what) {
      if (!equal) {
        throw fail(field + "." + what, "'" + part.name + "' runs in '" + host->name +
                                           "': its " + what + " must be the container's");
      }
    };
    same(part.own_args == host->own_args, "args");
    same(part.own_profile == host->own_profile, "profile");
    same(part.role == host->role, "host_role");
    same(part.own_cpus == host->own_cpus, "cpus");
    same(part.spec.env.empty(), "env");
    host->spec.args.push_back("--component");
    host->spec.args.push_back(part.component +
                              (part.component_config.empty() ? "" : "=" + part.component_config));
    keep[i] = false;
  }
  for (std::size_t i = 0; i < processes->size(); ++i) {
    const auto& args = (*processes)[i].spec.args;
    if (is_container((*processes)[i]) &&
        std::find(args.begin(), args.end(), "--component") == args.end()) {
      keep[i] = false;
    }
  }
  std::vector<PlannedProcess> kept;
  for (std::size_t i = 0; i < processes->size(); ++i) {
    if (keep[i]) kept.push_back(std::move((*processes)[i]));
  }
  *processes = std::move(kept);
}

}  // namespace

std::string SubstituteVariables(std::string_view text,
                                const std::map<std::string, std::string>& variables) {
  std::string out;
  out.reserve(text.size());
  std::size_t i = 0;
  while (i < text.size()) {
    if (text[i] == '$' && i + 1 < text.size() && text[i + 1] == '{') {
      const std::size_t close = text.find('}', i + 2);
      if (close == std::string_view::npos) {
        throw std::invalid_argument("unclosed variable in '" + std::string(text) + "'");
      }
      const std::string name(text.substr(i + 2, close - i - 2));
      const auto found = variables.find(name);
      if (found == variables.end()) {
        std::string known;
        for (const auto& [key, value] : variables) known += (known.empty() ? "" : ", ") + key;
        throw std::invalid_argument("unknown variable ${" + name + "} (known: " + known + ")");
      }
      out += found->second;
      i = close + 1;
    } else {
      out.push_back(text[i]);
      ++i;
    }
  }
  return out;
}

LaunchPlan BuildLaunchPlan(const LaunchFile& file, const ConfigLocations& locations,
                           const std::string& launch_file_path, const LaunchOptions& options) {
  const auto fail = [&](const std::string& field, const std::string& message) -> ConfigError {
    const std::string where = locations.Describe(file, field);
    int line = 0;
    int column = 0;
    if (where.size() > locations.file().size()) {
      std::sscanf(where.c_str() + locations.file().size(), ":%d:%d", &line, &column);
    }
    return ConfigError(locations.file(), line, column,
                       "launch." + field + ": " + message + " at " + where);
  };

  LaunchPlan plan;
  plan.description = file.description();
  const double grace = file.shutdown_grace_s();
  if (!(grace > 0.0 && grace <= 120.0)) {
    throw fail("shutdown_grace_s", "must be in (0, 120], got " + std::to_string(grace));
  }
  plan.shutdown_grace_s = grace;

  // Variables: built-ins, then the file's declared defaults, then --set.
  const std::string vehicle = options.vehicle.value_or(file.vehicle());
  const unsigned domain = options.domain_id.value_or(file.domain_id());
  const std::string profile = options.profile.value_or(file.profile());
  const std::string discovery_server = options.discovery_server.value_or(file.discovery_server());
  const fs::path launch_dir = fs::absolute(launch_file_path).parent_path();
  plan.output_dir =
      options.output_dir.empty()
          ? (fs::current_path() / "flowindi_out" / fs::path(launch_file_path).stem()).string()
          : fs::absolute(options.output_dir).string();
  std::map<std::string, std::string> vars = {
      {"vehicle", vehicle},     {"domain", std::to_string(domain)},
      {"profile", profile},     {"output_dir", plan.output_dir},
      {"share", ShareDir()},    {"config_dir", ShareFile("config")},
      {"bin", ExecutableDir()}, {"launch_dir", launch_dir.string()},
  };
  for (int i = 0; i < file.variable_size(); ++i) {
    const auto& variable = file.variable(i);
    if (variable.name().empty()) {
      throw fail("variable[" + std::to_string(i) + "].name", "must not be empty");
    }
    vars[variable.name()] = variable.value();
  }
  const auto declared = [&](const std::string& name) {
    return std::any_of(file.variable().begin(), file.variable().end(),
                       [&](const auto& v) { return v.name() == name; });
  };
  const auto declared_names = [&] {
    std::string names;
    for (const auto& v : file.variable()) names += (names.empty() ? "" : ", ") + v.name();
    return names.empty() ? std::string("none") : names;
  };
  for (const auto& [name, value] : options.variables) {
    if (!declared(name)) {
      throw ConfigError(locations.file(), 0, 0,
                        "--set " + name + ": the launch file " + locations.file() +
                            " declares no such variable (it declares: " + declared_names() + ")");
    }
    vars[name] = value;
  }
  // A value may refer to other variables (mission: "${share}/missions/${scenario}.console"); it
  // is resolved after --set, so it follows what the user chose.
  std::map<std::string, std::string> resolved_vars = ResolveVariableReferences(vars, locations);
  if (file.has_setup()) {
    const std::string field = "setup";
    std::vector<std::string> args;
    for (int a = 0; a < file.setup().args_size(); ++a) {
      try {
        args.push_back(SubstituteVariables(file.setup().args(a), resolved_vars));
      } catch (const std::invalid_argument& e) {
        throw fail(field + ".args[" + std::to_string(a) + "]", e.what());
      }
    }
    const double timeout_s = file.setup().timeout_s();
    if (!(timeout_s > 0.0 && timeout_s <= 600.0)) {
      throw fail(field + ".timeout_s", "must be in (0, 600], got " + std::to_string(timeout_s));
    }
    const std::optional<std::string> executable = FindExecutable(file.setup().executable());
    if (!executable) {
      throw fail(field + ".executable", "no executable '" + file.setup().executable() +
                                            "' next to " + ExecutableDir() + " or in PATH");
    }
    // What the setup says is a default, under --set.
    for (const auto& [name, value] : RunSetup(*executable, args, timeout_s)) {
      if (!declared(name)) {
        throw fail(field, "the setup command set '" + name +
                              "', which the launch file does not declare (it declares: " +
                              declared_names() + ")");
      }
      if (options.variables.count(name) == 0) vars[name] = value;
    }
    resolved_vars = ResolveVariableReferences(vars, locations);
  }
  vars = std::move(resolved_vars);

  std::set<std::string> names;
  const auto plan_one = [&](const LaunchProcess& process,
                            const std::string& field) -> std::optional<PlannedProcess> {
    const auto substitute = [&](const std::string& text, const std::string& subfield) {
      try {
        return SubstituteVariables(text, vars);
      } catch (const std::invalid_argument& e) {
        throw fail(field + "." + subfield, e.what());
      }
    };
    PlannedProcess out;
    out.name = process.name();
    if (out.name.empty()) throw fail(field + ".name", "must not be empty");
    if (!names.insert(out.name).second) {
      throw fail(field + ".name", "'" + out.name + "' is used twice");
    }
    out.role = process.host_role();
    if (out.role != "simulation" && out.role != "vehicle" && out.role != "ground_station") {
      throw fail(field + ".host_role",
                 "must be simulation, vehicle or ground_station, got '" + out.role + "'");
    }
    if (!options.roles.empty() && options.roles.count(out.role) == 0) return std::nullopt;

    const std::string enabled = substitute(process.enabled(), "enabled");
    if (enabled != "true" && enabled != "false") {
      throw fail(field + ".enabled", "must be true or false, got '" + enabled + "'");
    }
    if (enabled == "false") return std::nullopt;

    const std::string executable = substitute(process.executable(), "executable");
    if (executable.empty()) throw fail(field + ".executable", "must not be empty");
    if (const auto found = FindExecutable(executable)) {
      out.spec.executable = *found;
    } else {
      throw fail(field + ".executable",
                 "no executable '" + executable + "' next to " + ExecutableDir() + " or in PATH");
    }
    if (access(out.spec.executable.c_str(), X_OK) != 0) {
      throw fail(field + ".executable", "'" + out.spec.executable + "' is not executable");
    }

    if (process.has_config()) {
      const std::string config = substitute(process.config(), "config");
      fs::path resolved = config;
      if (resolved.is_relative()) {
        resolved = fs::exists(launch_dir / config) ? launch_dir / config
                                                   : fs::path(ShareFile("config/" + config));
      }
      if (!fs::is_regular_file(resolved)) {
        throw fail(field + ".config", "no config file '" + config + "' (looked in " +
                                          launch_dir.string() + " and " + ShareFile("config") +
                                          ")");
      }
      out.component_config = resolved.lexically_normal().string();
      out.spec.args.push_back("--config");
      out.spec.args.push_back(out.component_config);
    }
    out.own_profile = process.has_profile() ? substitute(process.profile(), "profile") : profile;
    if (!process.plain()) {
      out.spec.args.insert(out.spec.args.end(), {"--vehicle", vehicle, "--domain",
                                                 std::to_string(domain), "--profile",
                                                 out.own_profile});
      if (!discovery_server.empty()) {
        out.spec.args.insert(out.spec.args.end(), {"--discovery-server", discovery_server});
      }
      if (IsSecureProfile(out.own_profile)) {
        const std::string dir = options.security_dir.value_or(
            substitute(file.security_dir(), "security_dir"));
        if (dir.empty()) {
          throw fail(field + ".profile", "profile " + out.own_profile +
                                             " needs a security folder: security_dir in the "
                                             "launch file or flowindi_launch --security-dir");
        }
        out.spec.args.insert(out.spec.args.end(),
                             {"--security-dir", fs::absolute(dir).lexically_normal().string()});
      }
    }
    for (int a = 0; a < process.args_size(); ++a) {
      out.own_args.push_back(substitute(process.args(a), "args[" + std::to_string(a) + "]"));
    }
    out.spec.args.insert(out.spec.args.end(), out.own_args.begin(), out.own_args.end());
    out.container = substitute(process.container(), "container");
    out.component = fs::path(executable).filename().string();
    if (out.component.rfind("flowindi_", 0) == 0) out.component.erase(0, 9);
    for (int e = 0; e < process.env_size(); ++e) {
      out.spec.env[process.env(e).name()] =
          substitute(process.env(e).value(), "env[" + std::to_string(e) + "].value");
    }
    const auto netns = options.netns.find(out.role);
    if (netns != options.netns.end()) out.spec.wrapper = {"ip", "netns", "exec", netns->second};

    for (int c = 0; c < process.cpus_size(); ++c) {
      if (process.cpus(c) >= ConfiguredCpus()) {
        throw fail(field + ".cpus", "CPU " + std::to_string(process.cpus(c)) +
                                        " does not exist: this host has CPUs 0.." +
                                        std::to_string(ConfiguredCpus() - 1));
      }
      out.spec.cpus.push_back(process.cpus(c));
    }
    out.own_cpus = out.spec.cpus;

    out.on_exit = process.on_exit();
    out.max_restarts = process.max_restarts();
    if (out.max_restarts > 100) throw fail(field + ".max_restarts", "must be in [0, 100]");
    out.restart_delay_s = process.restart_delay_s();
    if (!(out.restart_delay_s >= 0.0 && out.restart_delay_s <= 60.0)) {
      throw fail(field + ".restart_delay_s", "must be in [0, 60]");
    }
    out.start_delay_s = process.start_delay_s();
    if (!(out.start_delay_s >= 0.0 && out.start_delay_s <= 600.0)) {
      throw fail(field + ".start_delay_s", "must be in [0, 600]");
    }
    return out;
  };
  std::vector<std::string> fields;  // of plan.processes
  for (int i = 0; i < file.process_size(); ++i) {
    if (auto p = plan_one(file.process(i), "process[" + std::to_string(i) + "]")) {
      plan.processes.push_back(std::move(*p));
      fields.push_back("process[" + std::to_string(i) + "]");
    }
  }
  ComposeContainers(fields, fail, &plan.processes);
  for (int i = 0; i < file.after_size(); ++i) {
    if (auto p = plan_one(file.after(i), "after[" + std::to_string(i) + "]")) {
      plan.after.push_back(std::move(*p));
    }
  }
  if (plan.processes.empty()) {
    throw ConfigError(locations.file(), 0, 0,
                      locations.file() + ": no process to start" +
                          (options.roles.empty() ? "" : " for the selected roles"));
  }
  return plan;
}

std::set<std::string> FastDdsShmFiles() {
  std::set<std::string> names;
  std::error_code error;
  for (const auto& entry : fs::directory_iterator("/dev/shm", error)) {
    const std::string name = entry.path().filename().string();
    if (IsFastDdsShmName(name)) names.insert(name);
  }
  return names;
}

std::vector<std::string> RemoveOrphanedShm(const std::set<std::string>& keep) {
  std::vector<std::string> removed;
  // The files first, then who uses them: a file that another run creates in between is then
  // either not listed or already held by its creator. The other order unlinked live segments
  // of runs starting alongside (their peers then lost samples, or crashed).
  std::set<std::string> candidates;
  for (const std::string& name : FastDdsShmFiles()) {
    if (keep.count(name) == 0) candidates.insert(name);
  }
  // Nothing new: no need to ask every process what it maps (a walk of /proc, long on a
  // loaded machine, in the way of a prompt exit).
  if (candidates.empty()) return removed;
  const std::set<std::string> in_use = ShmFilesInUse();
  for (const std::string& name : candidates) {
    if (in_use.count(name) != 0) continue;
    const std::string path = "/dev/shm/" + name;
    struct stat info {};
    if (stat(path.c_str(), &info) != 0 || info.st_uid != geteuid()) continue;
    if (unlink(path.c_str()) == 0) removed.push_back(name);
  }
  return removed;
}

struct Launcher::Running {
  const PlannedProcess* plan = nullptr;
  std::unique_ptr<Subprocess> process;
  unsigned restarts = 0;
  bool finished = false;
  std::optional<int> status;
  std::optional<std::chrono::steady_clock::time_point> restart_at;
};

Launcher::Launcher(LaunchPlan plan) : plan_(std::move(plan)) {
  for (const auto& p : plan_.processes) name_width_ = std::max(name_width_, p.name.size());
  for (const auto& p : plan_.after) name_width_ = std::max(name_width_, p.name.size());
}

void Launcher::Print(const std::string& name, const std::string& line, bool is_stderr) {
  std::lock_guard<std::mutex> lock(g_print_mutex);
  std::ostream& out = is_stderr ? std::cerr : std::cout;
  out << std::left << std::setw(static_cast<int>(name_width_)) << name << " | " << line
      << std::endl;
}

std::unique_ptr<Subprocess> Launcher::Start(const PlannedProcess& process) {
  std::string command;
  for (const std::string& w : process.spec.wrapper) command += QuoteForDisplay(w) + " ";
  command += QuoteForDisplay(process.spec.executable);
  for (const std::string& a : process.spec.args) command += " " + QuoteForDisplay(a);
  std::string cpus;
  for (const unsigned cpu : process.spec.cpus)
    cpus += (cpus.empty() ? "" : ",") + std::to_string(cpu);
  log_.Info("start", {{"process", process.name},
                      {"role", process.role},
                      {"command", command},
                      {"cpus", cpus.empty() ? std::string("any") : cpus}});
  const std::string name = process.name;
  return std::make_unique<Subprocess>(
      process.spec,
      [this, name](const std::string& line, bool is_stderr) { Print(name, line, is_stderr); });
}

void Launcher::StopAll(std::vector<Running>& running) {
  // SIGTERM to everything still running, newest first, then wait for all within the grace.
  for (auto it = running.rbegin(); it != running.rend(); ++it) {
    if (it->process && it->process->Running()) it->process->Signal(SIGTERM);
  }
  const auto deadline =
      std::chrono::steady_clock::now() + std::chrono::duration<double>(plan_.shutdown_grace_s);
  for (Running& r : running) {
    if (!r.process) continue;
    const auto left = deadline - std::chrono::steady_clock::now();
    std::optional<int> status = r.process->Wait(std::max(left, decltype(left)::zero()));
    if (!status) {
      log_.Warn("kill", {{"process", r.plan->name},
                         {"reason", "did not stop within the grace period"},
                         {"grace_s", plan_.shutdown_grace_s}});
      status = r.process->Stop(std::chrono::milliseconds(0));
    }
    if (!r.finished) {
      r.status = status;
      r.finished = true;
    }
    r.process.reset();  // joins its output readers, kills what is left of its group
  }
  // Grandchildren that outlived their group leader were re-parented to us (subreaper).
  while (waitpid(-1, nullptr, WNOHANG) > 0) {
  }
}

int Launcher::Run() {
  prctl(PR_SET_CHILD_SUBREAPER, 1);
  const std::set<std::string> shm_before = FastDdsShmFiles();
  std::error_code error;
  fs::create_directories(plan_.output_dir, error);
  if (error) {
    log_.Error("output_dir", {{"path", plan_.output_dir}, {"error", error.message()}});
    return kExitFailure;
  }
  if (!plan_.description.empty()) log_.Info("run", {{"description", plan_.description}});
  log_.Info("output", {{"dir", plan_.output_dir}});

  const bool has_complete =
      std::any_of(plan_.processes.begin(), plan_.processes.end(),
                  [](const PlannedProcess& p) { return p.on_exit == LaunchProcess::COMPLETE; });
  std::vector<Running> running;
  running.reserve(plan_.processes.size());
  int run_status = kExitOk;
  bool interrupted = false;
  bool ended = false;

  for (const PlannedProcess& process : plan_.processes) {
    if (process.start_delay_s > 0.0 &&
        WaitForShutdown(std::chrono::duration<double>(process.start_delay_s))) {
      interrupted = true;
      break;
    }
    Running r;
    r.plan = &process;
    try {
      r.process = Start(process);
    } catch (const std::exception& e) {
      log_.Error("start_failed", {{"process", process.name}, {"error", e.what()}});
      run_status = kExitFailure;
      ended = true;
      running.push_back(std::move(r));
      break;
    }
    running.push_back(std::move(r));
  }

  while (!ended && !interrupted) {
    if (ShutdownRequested()) {
      interrupted = true;
      break;
    }
    bool any_alive = false;
    for (Running& r : running) {
      if (r.restart_at && std::chrono::steady_clock::now() >= *r.restart_at) {
        r.restart_at.reset();
        ++r.restarts;
        log_.Warn(
            "restart",
            {{"process", r.plan->name}, {"attempt", r.restarts}, {"max", r.plan->max_restarts}});
        r.process.reset();
        r.process = Start(*r.plan);
      }
      if (r.finished || !r.process || r.restart_at) {
        any_alive = any_alive || r.restart_at.has_value();
        continue;
      }
      if (r.process->Running()) {
        any_alive = true;
        continue;
      }
      const int status = *r.process->exit_status();
      const bool clean = status == 0;
      const LogLevel level = clean ? LogLevel::kInfo : LogLevel::kError;
      log_.Log(level, "exited", {{"process", r.plan->name}, {"how", DescribeExit(status)}});
      switch (r.plan->on_exit) {
        case LaunchProcess::IGNORE:
          r.finished = true;
          r.status = status;
          break;
        case LaunchProcess::RESTART:
          if (r.restarts < r.plan->max_restarts) {
            r.restart_at = std::chrono::steady_clock::now() +
                           std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                               std::chrono::duration<double>(r.plan->restart_delay_s));
            any_alive = true;
            break;
          }
          log_.Error("gave_up", {{"process", r.plan->name}, {"restarts", r.restarts}});
          r.finished = true;
          r.status = status;
          run_status = kExitFailure;
          ended = true;
          break;
        case LaunchProcess::COMPLETE:
          r.finished = true;
          r.status = status;
          run_status = status == 0 ? kExitOk : kExitFailure;
          ended = true;
          break;
        case LaunchProcess::STOP_ALL:
        default:
          r.finished = true;
          r.status = status;
          // Ending before the process that completes the run is a failure even when clean
          // (a simulator that reached its time limit before the mission was flown).
          if (!clean || has_complete) run_status = kExitFailure;
          ended = true;
          log_.Log(level, "stopping_all", {{"because", r.plan->name}});
          break;
      }
      if (ended) break;
    }
    if (ended) break;
    if (!any_alive) {
      ended = true;  // every process ended by itself (all IGNORE)
      break;
    }
    WaitForShutdown(std::chrono::milliseconds(20));
  }
  if (interrupted) {
    log_.Info("interrupted", {{"signal", ShutdownSignal()}});
    if (has_complete) run_status = kExitFailure;
  }
  StopAll(running);

  if (!interrupted) {
    for (const PlannedProcess& step : plan_.after) {
      std::unique_ptr<Subprocess> process;
      try {
        process = Start(step);
      } catch (const std::exception& e) {
        log_.Error("start_failed", {{"process", step.name}, {"error", e.what()}});
        run_status = kExitFailure;
        continue;
      }
      std::optional<int> status;
      while (!(status = process->Wait(std::chrono::milliseconds(50)))) {
        if (ShutdownRequested()) {
          status = process->Stop(std::chrono::duration<double>(plan_.shutdown_grace_s));
          break;
        }
      }
      process.reset();
      const LogLevel level = *status == 0 ? LogLevel::kInfo : LogLevel::kError;
      log_.Log(level, "exited", {{"process", step.name}, {"how", DescribeExit(*status)}});
      if (*status != 0) run_status = kExitFailure;
    }
  }

  const std::vector<std::string> removed = RemoveOrphanedShm(shm_before);
  if (!removed.empty()) {
    log_.Warn("shm_cleaned", {{"files", removed.size()},
                              {"reason", "left by processes that did not shut down cleanly"}});
  }
  for (const Running& r : running) {
    log_.Info("summary", {{"process", r.plan->name},
                          {"result", r.status ? DescribeExit(*r.status) : "not started"},
                          {"restarts", r.restarts}});
  }
  log_.Info("done", {{"status", run_status}, {"output_dir", plan_.output_dir}});
  return run_status;
}

}  // namespace flowindi::runtime
