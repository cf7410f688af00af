#include "flowindi/campaign/runner.h"

#include <poll.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <regex>
#include <set>
#include <sstream>

#include <sys/prctl.h>
#include <sys/wait.h>

#include "flowindi/campaign/summary.h"
#include "flowindi/runtime/config.h"
#include "flowindi/runtime/paths.h"

namespace flowindi::campaign {
namespace {

namespace fs = std::filesystem;

std::atomic<bool> g_interrupted{false};

void OnSignal(int) {
  g_interrupted.store(true);
}

std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

void WriteAll(const std::string& path, const std::string& text) {
  const std::string temporary = path + ".part";
  {
    std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
    out << text;
    if (!out) throw std::runtime_error("cannot write " + temporary);
  }
  fs::rename(temporary, path);
}

// The campaign as it bears on results already flown: everything but how many seeds.
std::string Identity(const config::CampaignConfig& config) {
  config::CampaignConfig copy = config;
  copy.clear_seeds();
  copy.clear_description();
  return runtime::ToTextFormat(copy);
}

std::string Clock(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0.0) return "--:--";
  const auto s = static_cast<long long>(std::llround(seconds));
  char text[32];
  if (s >= 3600) {
    std::snprintf(text, sizeof(text), "%lld:%02lld:%02lld", s / 3600, (s / 60) % 60, s % 60);
  } else {
    std::snprintf(text, sizeof(text), "%lld:%02lld", s / 60, s % 60);
  }
  return text;
}

struct Worker {
  pid_t pid = -1;
  FILE* to = nullptr;  // run indices
  int from = -1;       // result lines
  std::string buffer;  // a result line being read
  long running = -1;   // the run index it flies, -1 idle
};

// The worker's loop: a run index per line in, its CSV line out. Never returns.
[[noreturn]] void WorkerMain(const Campaign& campaign, int in_fd, int out_fd) {
  signal(SIGINT, SIG_IGN);  // Ctrl-C reaches the whole group; the parent decides
  signal(SIGTERM, SIG_DFL);
  FILE* in = fdopen(in_fd, "r");
  FILE* out = fdopen(out_fd, "w");
  char line[64];
  while (in != nullptr && out != nullptr && std::fgets(line, sizeof(line), in) != nullptr) {
    const long index = std::strtol(line, nullptr, 10);
    const RunRow row = campaign.Fly(campaign.runs().at(static_cast<std::size_t>(index)));
    std::fputs(CsvLine(campaign.columns(), row).c_str(), out);
    std::fflush(out);
  }
  _exit(0);
}

bool Spawn(const Campaign& campaign, Worker* worker, const std::vector<Worker>& others) {
  int down[2], up[2];
  if (pipe(down) != 0) return false;
  if (pipe(up) != 0) {
    close(down[0]);
    close(down[1]);
    return false;
  }
  std::fflush(nullptr);
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid < 0) return false;
  if (pid == 0) {
    // A parent killed outright (SIGKILL, a crash) takes its workers with it, rather than
    // leaving them to fly the runs it handed out to nobody.
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (getppid() != parent) _exit(1);  // it died before the line above
    close(down[1]);
    close(up[0]);
    for (const Worker& other : others) {
      if (other.to != nullptr) std::fclose(other.to);
      if (other.from >= 0) close(other.from);
    }
    WorkerMain(campaign, down[0], up[1]);
  }
  close(down[0]);
  close(up[1]);
  worker->pid = pid;
  worker->to = fdopen(down[1], "w");
  worker->from = up[0];
  worker->buffer.clear();
  worker->running = -1;
  return worker->to != nullptr;
}

void Stop(Worker* worker, bool kill_it) {
  if (worker->to != nullptr) std::fclose(worker->to);
  worker->to = nullptr;
  if (worker->pid > 0) {
    if (kill_it) kill(worker->pid, SIGKILL);
    waitpid(worker->pid, nullptr, 0);
  }
  if (worker->from >= 0) close(worker->from);
  worker->from = -1;
  worker->pid = -1;
}

void WriteResults(const Campaign& campaign, const std::vector<RunRow>& rows,
                  const std::string& out_dir) {
  const std::string title = campaign.config().description().empty()
                                ? fs::path(campaign.path()).stem().string()
                                : campaign.config().description();
  const std::vector<GroupSummary> groups = Summarise(rows);
  WriteAll(out_dir + "/runs.json", RowsJson(rows, campaign.columns()));
  WriteAll(out_dir + "/summary.md", SummaryMarkdown(groups, title));
  WriteAll(out_dir + "/summary.json", SummaryJson(groups, title));
}

}  // namespace

int RunCampaign(const Campaign& campaign, const RunnerOptions& options) {
  const std::string& out_dir = options.out_dir;
  fs::create_directories(out_dir);
  const std::string csv_path = out_dir + "/runs.csv";
  const std::string identity_path = out_dir + "/campaign.pbtxt";
  const std::string identity = Identity(campaign.config());
  if (options.restart) {
    fs::remove(csv_path);
  } else if (fs::exists(identity_path) && ReadAll(identity_path) != identity) {
    std::cerr << "flowindi_campaign: " << out_dir
              << " holds the results of another campaign (its scenarios, controllers or "
                 "perturbations differ); choose another --out, or --restart to replace them\n";
    return 2;
  }
  WriteAll(identity_path, identity);

  std::vector<RunRow> rows;
  std::set<std::string> done;
  if (fs::exists(csv_path)) {
    try {
      rows = ReadCsv(ReadAll(csv_path), campaign.columns());
    } catch (const std::invalid_argument& error) {
      std::cerr << "flowindi_campaign: " << csv_path << ": " << error.what()
                << "; choose another --out, or --restart to replace it\n";
      return 2;
    }
    for (const RunRow& row : rows) done.insert(row.at("run"));
    // Rewritten whole: a line cut short by an interruption is dropped here.
    std::string text = CsvHeader(campaign.columns());
    for (const RunRow& row : rows) text += CsvLine(campaign.columns(), row);
    WriteAll(csv_path, text);
  } else {
    WriteAll(csv_path, CsvHeader(campaign.columns()));
  }

  const std::regex filter(options.filter.empty() ? ".*" : options.filter);
  std::vector<std::size_t> pending;
  std::size_t wanted = 0;
  for (std::size_t i = 0; i < campaign.runs().size(); ++i) {
    if (!std::regex_search(campaign.runs()[i].id, filter)) continue;
    ++wanted;
    if (done.count(campaign.runs()[i].id) == 0) pending.push_back(i);
  }
  std::cerr << "flowindi_campaign: " << wanted << " runs, " << wanted - pending.size()
            << " already in " << csv_path << ", " << pending.size() << " to fly on " << options.jobs
            << " worker" << (options.jobs == 1 ? "" : "s") << "\n";

  FILE* csv = std::fopen(csv_path.c_str(), "a");
  if (csv == nullptr) {
    std::cerr << "flowindi_campaign: cannot append to " << csv_path << "\n";
    return 1;
  }
  struct sigaction action {};
  action.sa_handler = OnSignal;
  sigemptyset(&action.sa_mask);
  struct sigaction old_int {
  }, old_term{};
  sigaction(SIGINT, &action, &old_int);
  sigaction(SIGTERM, &action, &old_term);
  signal(SIGPIPE, SIG_IGN);

  const bool tty = isatty(STDERR_FILENO) != 0;
  const auto started = std::chrono::steady_clock::now();
  auto last_report = started;
  std::size_t next = 0, finished = 0, failed = 0, errors = 0;
  const std::size_t total = pending.size();
  std::vector<Worker> workers(static_cast<std::size_t>(std::min<std::size_t>(
      static_cast<std::size_t>(std::max(1, options.jobs)), std::max<std::size_t>(total, 1))));
  bool spawn_failed = false;
  for (Worker& w : workers) {
    if (total > 0 && !Spawn(campaign, &w, workers)) spawn_failed = true;
  }
  const auto dispatch = [&](Worker& w) {
    if (w.pid <= 0 || w.running >= 0 || next >= total || g_interrupted.load()) return;
    w.running = static_cast<long>(pending[next++]);
    std::fprintf(w.to, "%ld\n", w.running);
    std::fflush(w.to);
  };
  const auto report = [&](bool force) {
    const auto now = std::chrono::steady_clock::now();
    const double elapsed = std::chrono::duration<double>(now - started).count();
    if (!force && !tty && now - last_report < std::chrono::seconds(10)) return;
    last_report = now;
    const double eta = finished > 0 ? elapsed / static_cast<double>(finished) *
                                          static_cast<double>(total - finished)
                                    : std::numeric_limits<double>::quiet_NaN();
    char line[200];
    std::snprintf(
        line, sizeof(line), "campaign [%zu/%zu] %5.1f %%  elapsed %s  ETA %s  failed %zu%s",
        finished, total,
        total > 0 ? 100.0 * static_cast<double>(finished) / static_cast<double>(total) : 100.0,
        Clock(elapsed).c_str(), Clock(eta).c_str(), failed,
        errors > 0 ? (" (errors " + std::to_string(errors) + ")").c_str() : "");
    std::cerr << (tty ? "\r" : "") << line << (tty ? "\033[K" : "\n") << std::flush;
  };
  for (Worker& w : workers) dispatch(w);

  while (finished < total && !g_interrupted.load() && !spawn_failed) {
    std::vector<pollfd> fds;
    for (const Worker& w : workers) fds.push_back({w.from, POLLIN, 0});
    const int ready = poll(fds.data(), fds.size(), 500);
    if (ready < 0 && errno != EINTR) break;
    for (std::size_t i = 0; i < workers.size(); ++i) {
      Worker& w = workers[i];
      if (w.from < 0 || (fds[i].revents & (POLLIN | POLLHUP | POLLERR)) == 0) continue;
      char chunk[4096];
      const ssize_t n = read(w.from, chunk, sizeof(chunk));
      if (n > 0) {
        w.buffer.append(chunk, static_cast<std::size_t>(n));
        std::size_t end;
        while ((end = w.buffer.find('\n')) != std::string::npos) {
          const std::string line = w.buffer.substr(0, end + 1);
          w.buffer.erase(0, end + 1);
          std::vector<RunRow> parsed =
              ReadCsv(CsvHeader(campaign.columns()) + line, campaign.columns());
          if (parsed.empty()) continue;
          std::fputs(line.c_str(), csv);
          std::fflush(csv);
          const RunRow& row = parsed.front();
          ++finished;
          if (row.at("success") != "1") {
            ++failed;
            if (row.at("outcome").rfind("error:", 0) == 0) ++errors;
            std::cerr << (tty ? "\r\033[K" : "") << "FAIL " << row.at("run") << ": "
                      << row.at("outcome") << "\n";
          }
          rows.push_back(std::move(parsed.front()));
          w.running = -1;
          report(false);
          dispatch(w);
        }
      } else if (n == 0 || (n < 0 && errno != EINTR)) {
        // The worker died: its run is recorded as an error, and a new worker takes over.
        int status = 0;
        waitpid(w.pid, &status, 0);
        w.pid = -1;
        Stop(&w, false);
        if (w.running >= 0) {
          const PlannedRun& run = campaign.runs()[static_cast<std::size_t>(w.running)];
          RunRow row = campaign.BaseRow(run);
          row.fields["success"] = "0";
          row.fields["outcome"] =
              "error: the worker flying it died" +
              (WIFSIGNALED(status) ? " (signal " + std::to_string(WTERMSIG(status)) + ")"
                                   : std::string());
          std::fputs(CsvLine(campaign.columns(), row).c_str(), csv);
          std::fflush(csv);
          ++finished;
          ++failed;
          ++errors;
          rows.push_back(row);
          w.running = -1;
        }
        if (next < total && !Spawn(campaign, &w, workers)) spawn_failed = true;
        dispatch(w);
      }
    }
  }
  const bool interrupted = g_interrupted.load() || finished < total;
  for (Worker& w : workers) Stop(&w, interrupted);
  std::fclose(csv);
  sigaction(SIGINT, &old_int, nullptr);
  sigaction(SIGTERM, &old_term, nullptr);
  report(true);
  if (tty) std::cerr << "\n";

  // The summary covers every run flown so far, including those of earlier sessions.
  WriteResults(campaign, rows, out_dir);
  std::cerr << "flowindi_campaign: " << out_dir << "/summary.md, summary.json, runs.csv, "
            << "runs.json\n";
  if (interrupted) {
    std::cerr << "flowindi_campaign: "
              << (spawn_failed ? "could not start a worker process" : "interrupted") << " after "
              << finished << " of " << total
              << " runs; the same command resumes without flying the finished runs again\n";
    return 1;
  }
  if (options.plots) {
    const std::string plot = runtime::ExecutableDir() + "/flowindi_campaign_plot";
    if (fs::exists(plot)) {
      const std::string command = "'" + plot + "' '" + out_dir + "'";
      if (std::system(command.c_str()) != 0) {
        std::cerr << "flowindi_campaign: the plots could not be drawn (" << plot << ")\n";
      }
    }
  }
  std::cout << ReadAll(out_dir + "/summary.md");
  if (options.min_success_rate >= 0.0) {
    bool below = false;
    for (const GroupSummary& g : Summarise(rows)) {
      if (g.success_rate < options.min_success_rate) {
        std::cerr << "flowindi_campaign: " << g.scenario << "/" << g.controller << "/" << g.set
                  << " succeeded in " << g.successes << " of " << g.runs << " runs, below "
                  << options.min_success_rate << "\n";
        below = true;
      }
    }
    if (below) return 1;
  }
  return 0;
}

}  // namespace flowindi::campaign
