// flowindi_console: the operator's setpoint console (interactive, or scripted for tests and
// automation). Speaks control/setpoint; listens to control/telemetry, vehicle/status,
// flow/state, health and the setpoints of other consoles.
#include <histedit.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <clocale>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <cwchar>
#include <fstream>
#include <functional>
#include <iostream>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <sys/ioctl.h>

#include "flowindi/config/ground_station.pb.h"
#include "flowindi/ground_station/console_session.h"
#include "flowindi/runtime/node.h"
#include "flowindi/runtime/shutdown.h"
#include "flowindi_msgs/msg/FlowStatePubSubTypes.h"
#include "flowindi_msgs/msg/HealthPubSubTypes.h"
#include "flowindi_msgs/msg/SetpointPubSubTypes.h"
#include "flowindi_msgs/msg/TelemetryPubSubTypes.h"
#include "flowindi_msgs/msg/VehicleStatusPubSubTypes.h"

namespace {

namespace rt = flowindi::runtime;
namespace gs = flowindi::ground_station;
namespace msgs = flowindi_msgs::msg;

std::int64_t UnixNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

template <std::size_t N>
std::string FromChars(const std::array<char, N>& chars) {
  std::size_t n = 0;
  while (n < N && chars[n] != '\0') ++n;
  return std::string(chars.data(), n);
}

// A node whose health turned ERROR, said as it happens (the status line shows it too).
void PrintHealthAlerts(gs::ConsoleStatus* status) {
  for (const std::string& alert : status->TakeHealthAlerts())
    std::cerr << "flowindi_console: " << alert << std::endl;
}

// control/setpoint writer of this console. Several consoles may run, one operator at a time:
// the topic has exclusive ownership, so a controller takes the setpoints of the strongest live
// console only (the primary; a backup has a lower strength) and, once that console's
// liveliness is lost, the next one's. Which setpoint wins never depends on stamps, which come
// from different clocks (simulation time for a scheduled mission, Unix time otherwise). This
// console's own reader, with the same QoS, sees what the controller takes: whose setpoints
// hold the vehicle.
class SetpointLink final : public gs::SetpointSink {
 public:
  // history_depth: setpoints a controller that matches late still receives (1: the current
  // one; a console scheduling in simulation time keeps every setpoint it sent ahead).
  SetpointLink(rt::Node* node, std::string source, gs::ConsoleStatus* status,
               std::int32_t history_depth, bool backup)
      : node_(node), source_(std::move(source)), status_(status), backup_(backup) {
    qos_.history_depth = history_depth;
    qos_.ownership_strength = backup ? rt::kBackupConsoleStrength : rt::kPrimaryConsoleStrength;
  }

  // Console thread only. The lock is not held while writing: Fast DDS delivers to this
  // process's own reader synchronously, inside write().
  bool Send(const gs::SetpointRequest& request) override {
    msgs::Setpoint setpoint;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!publisher_) {
        publisher_ = node_->Advertise<msgs::SetpointPubSubType>(rt::topic::kControlSetpoint, qos_);
        const auto guid = publisher_->writer()->guid();
        std::memcpy(own_guid_, guid.guidPrefix.value, 12);
        std::memcpy(own_guid_ + 12, guid.entityId.value, 4);
        has_publisher_ = true;
      }
      resend_ = false;
    }
    if (request.at_stamp_ns) {
      // Scheduled in simulation time: the stamp is when it takes effect.
      setpoint.stamp_ns(*request.at_stamp_ns);
      setpoint.timing(msgs::SETPOINT_TIMING_AT_STAMP);
    } else {
      setpoint.stamp_ns(UnixNowNs());  // for the log only: arbitration is by ownership
      setpoint.timing(msgs::SETPOINT_TIMING_ON_ARRIVAL);
    }
    setpoint.sequence_number(sequence_++);
    setpoint.flow_radps(request.flow_radps);
    setpoint.mode_request(static_cast<std::uint8_t>(request.mode_request));
    std::array<char, 16> source{};
    std::copy_n(source_.begin(), std::min<std::size_t>(source_.size(), 15), source.begin());
    setpoint.source(source);
    last_sent_ = setpoint;
    return publisher_->Publish(setpoint);
  }

  // DDS thread: a setpoint of the console that holds the vehicle (this one's included).
  void OnBusSetpoint(const msgs::Setpoint& setpoint, const rt::SampleMeta& meta) {
    std::lock_guard<std::mutex> lock(mutex_);
    const bool own = has_publisher_ && std::memcmp(meta.writer_guid, own_guid_, 16) == 0;
    const std::string holder = own ? source_ : FromChars(setpoint.source());
    if (!own) status_->OnBusSetpoint(setpoint.flow_radps(), rt::MonotonicClock().NowNs());
    if (holder != holder_) {
      holder_ = holder;
      holder_changed_ = true;
      status_->OnHolder(holder);
    }
  }

  // DDS thread: a matched console lost its liveliness. If it held the vehicle, the next
  // strongest now may; a backup sends its last setpoint again so that it takes effect.
  // Each reader finds the loss on its own timer, so the setpoint goes out half a lease later,
  // when every reader that heard the lost console's last assertion has found it too (one that
  // had not would refuse the sample as coming from a weaker writer).
  void OnLivelinessLost() {
    std::lock_guard<std::mutex> lock(mutex_);
    // Only a backup: the primary is the strongest, its setpoints hold anyway. (This console's
    // own reader takes its own samples whatever their strength, so it cannot tell.)
    if (!has_publisher_ || !backup_) return;
    resend_ = true;
    resend_at_ = std::chrono::steady_clock::now() + std::chrono::duration_cast<
                     std::chrono::steady_clock::duration>(std::chrono::duration<double>(
                     0.5 * rt::SettingsOf(rt::QosPreset::kSetpoint).liveliness_lease_s));
  }

  // The console's own control/setpoint reader: when it has fewer writers than at the last
  // look, a console was removed (its participant's lease ran out), and, as after a lost
  // liveliness, this console's last setpoint goes out again.
  void WatchWriters(const rt::Subscription<msgs::SetpointPubSubType>* reader) { reader_ = reader; }

  // Console thread: says who holds the vehicle when that changes; re-sends after a loss.
  void Poll() {
    if (reader_ != nullptr) {
      const std::int32_t writers = reader_->matched_writers();
      if (writers < writers_seen_) OnLivelinessLost();
      writers_seen_ = writers;
    }
    bool resend = false;
    std::string holder;
    bool changed = false;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      resend = resend_ && publisher_ != nullptr && std::chrono::steady_clock::now() >= resend_at_;
      if (resend) resend_ = false;
      changed = holder_changed_;
      holder_changed_ = false;
      holder = holder_;
    }
    if (changed) {
      node_->log().Info("setpoint_holder", {{"console", holder}, {"this_console", source_}});
      std::cout << (holder == source_ ? "this console ('" + holder + "') holds the vehicle"
                                      : "console '" + holder + "' holds the vehicle")
                << std::endl;
    }
    if (resend) {
      last_sent_.sequence_number(sequence_++);
      if (last_sent_.timing() == msgs::SETPOINT_TIMING_ON_ARRIVAL) last_sent_.stamp_ns(UnixNowNs());
      publisher_->Publish(last_sent_);
      node_->log().Info("setpoint_resent", {{"reason", "the console holding the vehicle lost "
                                                       "its liveliness"}});
    }
  }

  // Console thread: waits until every matched controller acknowledged what was sent.
  // A sample written before any reader matched lives only in this writer's history, so a
  // console about to exit first waits for a controller to match, then for its acknowledgment.
  // A shutdown request (SIGTERM, SIGINT) ends the wait at once: false.
  bool WaitDelivered(double timeout_s) {
    if (!publisher_) return true;
    const auto deadline =
        std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (!RemoteReaderMatched()) {
      if (std::chrono::steady_clock::now() >= deadline) return false;
      if (rt::WaitForShutdown(std::chrono::milliseconds(5))) return false;
    }
    while (!publisher_->WaitForAcknowledgments(0.05)) {
      if (rt::ShutdownRequested() || std::chrono::steady_clock::now() >= deadline) return false;
    }
    // A data-sharing reader acknowledges once the sample is in this writer's shared pool,
    // which disappears with this process: give its listener time to take the sample.
    return !rt::WaitForShutdown(std::chrono::milliseconds(300));
  }

 private:
  // The console's own control/setpoint reader (same participant) is always one of the
  // matched readers; Fast DDS 2.9 cannot list them (get_matched_subscriptions is unsupported).
  bool RemoteReaderMatched() const { return publisher_->matched_readers() >= 2; }

  rt::Node* node_;
  std::string source_;
  gs::ConsoleStatus* status_;
  bool backup_;
  rt::QosOverrides qos_;
  std::unique_ptr<rt::Publisher<msgs::SetpointPubSubType>> publisher_;  // console thread
  std::uint64_t sequence_ = 0;                                          // console thread
  msgs::Setpoint last_sent_;                                            // console thread
  const rt::Subscription<msgs::SetpointPubSubType>* reader_ = nullptr;  // console thread
  std::int32_t writers_seen_ = 0;                                       // console thread
  std::mutex mutex_;  // guards what the DDS thread reads and writes below
  bool has_publisher_ = false;
  std::uint8_t own_guid_[16] = {};
  std::string holder_;
  bool holder_changed_ = false;
  bool resend_ = false;
  std::chrono::steady_clock::time_point resend_at_;
};

// The live status line: the terminal's top row, kept out of the scrolling region so the
// line editor below never overwrites it.
class StatusLine {
 public:
  StatusLine(bool enabled, double period_s)
      : enabled_(enabled), period_ns_(static_cast<std::int64_t>(period_s * 1e9)) {
    if (!enabled_) return;
    rows_ = Rows();
    std::printf("\033[2;%dr\033[%d;1H", rows_, rows_);
    std::fflush(stdout);
  }
  ~StatusLine() {
    if (!enabled_) return;
    std::printf("\0337\033[r\0338\n");
    std::fflush(stdout);
  }
  bool enabled() const { return enabled_; }
  void Tick(const gs::ConsoleStatus& status, std::int64_t now_ns) {
    if (!enabled_ || now_ns - last_ns_ < period_ns_) return;
    last_ns_ = now_ns;
    const int rows = Rows();
    if (rows != rows_) {
      rows_ = rows;
      std::printf("\0337\033[2;%dr\0338", rows_);
    }
    std::string line = status.StatusLine(now_ns);
    const std::size_t columns = Columns();
    if (line.size() > columns) line.resize(columns);
    std::printf("\0337\033[1;1H\033[2K\033[7m%s\033[0m\0338", line.c_str());
    std::fflush(stdout);
  }

 private:
  static int Rows() {
    winsize ws{};
    return ::ioctl(STDOUT_FILENO, TIOCGWINSZ, &ws) == 0 && ws.ws_row > 2 ? ws.ws_row : 24;
  }
  static std::size_t Columns() {
    winsize ws{};
    return ::ioctl(STDOUT_FILENO, TIOCGWINSZ, &ws) == 0 && ws.ws_col > 0 ? ws.ws_col : 80;
  }
  bool enabled_;
  std::int64_t period_ns_;
  std::int64_t last_ns_ = 0;
  int rows_ = 24;
};

// ---- line editing (libedit's native API) ----------------------------------------------------
//
// el_gets() blocks in the console thread; libedit reads each key through ReadKey(), which waits
// on stdin in short slices and, between keys, redraws the status line, says who holds the vehicle, re-sends a
// setpoint and notices SIGINT/SIGTERM (then reports end of input). All terminal output thus
// comes from one thread, after libedit has flushed its own.

struct Interactive {
  gs::ConsoleStatus* status = nullptr;
  SetpointLink* link = nullptr;
  StatusLine* status_line = nullptr;
  std::mbstate_t utf8{};
};
Interactive g_interactive;

int ReadKey(EditLine*, wchar_t* out) {
  while (true) {
    if (rt::ShutdownRequested()) return 0;
    g_interactive.link->Poll();
    if (!g_interactive.status_line->enabled()) PrintHealthAlerts(g_interactive.status);
    g_interactive.status_line->Tick(*g_interactive.status, rt::MonotonicClock().NowNs());
    pollfd fd{STDIN_FILENO, POLLIN, 0};
    const int ready = ::poll(&fd, 1, 50);
    if (ready < 0 && errno != EINTR) return -1;
    if (ready <= 0) continue;
    char byte = 0;
    const ssize_t n = ::read(STDIN_FILENO, &byte, 1);
    if (n == 0) return 0;
    if (n < 0) {
      if (errno == EINTR || errno == EAGAIN) continue;
      return -1;
    }
    const std::size_t used = std::mbrtowc(out, &byte, 1, &g_interactive.utf8);
    if (used == static_cast<std::size_t>(-2)) continue;  // inside a multi-byte character
    if (used == static_cast<std::size_t>(-1)) {
      g_interactive.utf8 = std::mbstate_t{};
      continue;
    }
    return 1;
  }
}

const char* Prompt(EditLine*) {
  return "flowindi> ";
}

// Tab: completes the command word (or lists the candidates).
unsigned char CompleteCommand(EditLine* el, int) {
  const LineInfo* line = el_line(el);
  const std::string before(line->buffer, line->cursor);
  if (before.find_first_of(" \t") != std::string::npos) return CC_ERROR;
  std::vector<std::string_view> matches;
  for (std::string_view word : gs::CommandWords()) {
    if (word.substr(0, before.size()) == before) matches.push_back(word);
  }
  if (matches.empty()) return CC_ERROR;
  if (matches.size() == 1) {
    el_insertstr(el, (std::string(matches[0].substr(before.size())) + " ").c_str());
    return CC_REFRESH;
  }
  std::printf("\n");
  for (std::string_view word : matches)
    std::printf("%.*s  ", static_cast<int>(word.size()), word.data());
  std::printf("\n");
  return CC_REDISPLAY;
}

std::string ExpandHome(const std::string& path) {
  if (path.rfind("~/", 0) != 0) return path;
  const char* home = std::getenv("HOME");
  return home == nullptr ? std::string() : std::string(home) + path.substr(1);
}

int RunInteractive(gs::ConsoleSession* session, gs::ConsoleStatus* status, SetpointLink* link,
                   const flowindi::config::ConsoleConfig& config, bool show_status) {
  std::setlocale(LC_CTYPE, "");
  const std::string history_path = ExpandHome(config.history_file());
  History* lines = history_init();
  HistEvent event;
  history(lines, &event, H_SETSIZE, static_cast<int>(config.history_size()));
  history(lines, &event, H_SETUNIQUE, 1);
  if (!history_path.empty()) history(lines, &event, H_LOAD, history_path.c_str());

  EditLine* el = el_init("flowindi_console", stdin, stdout, stderr);
  el_set(el, EL_EDITOR, "emacs");
  el_set(el, EL_PROMPT, Prompt);
  el_set(el, EL_HIST, history, lines);
  el_set(el, EL_SIGNAL, 0);
  el_set(el, EL_GETCFN, ReadKey);
  el_set(el, EL_ADDFN, "flowindi-complete", "complete a command", CompleteCommand);
  el_set(el, EL_BIND, "^I", "flowindi-complete", nullptr);
  el_set(el, EL_BIND, "^R", "em-inc-search-prev", nullptr);
  el_source(el, nullptr);  // the user's ~/.editrc, if any

  std::cout << "FlowINDI console. Type 'help' for commands, Tab completes, Up/Down and Ctrl-R "
               "search the history, Ctrl-D or 'quit' leaves.\n";
  StatusLine status_line(show_status, config.status_period_s());
  g_interactive.status = status;
  g_interactive.link = link;
  g_interactive.status_line = &status_line;
  while (!rt::ShutdownRequested()) {
    int count = 0;
    const char* raw = el_gets(el, &count);
    if (raw == nullptr || count <= 0) {  // Ctrl-D, or shutdown requested
      std::printf("\n");
      break;
    }
    std::string line(raw, static_cast<std::size_t>(count));
    while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.pop_back();
    if (line.find_first_not_of(" \t") != std::string::npos) {
      history(lines, &event, H_ENTER, line.c_str());
    }
    if (session->Execute(line) == gs::LineOutcome::kQuit) break;
  }
  g_interactive.status_line = nullptr;
  el_end(el);
  if (!history_path.empty()) history(lines, &event, H_SAVE, history_path.c_str());
  history_end(lines);
  return rt::kExitOk;
}

// The lines of a stdin that is not a terminal (a pipe, a file). Next() notices a shutdown
// request within 50 ms however long the writer keeps the pipe open and silent.
class StdinLines {
 public:
  // One line without its newline; false at end of input or on a shutdown request. `idle` runs
  // every 50 ms while no input comes.
  bool Next(std::string* line, const std::function<void()>& idle) {
    for (;;) {
      const std::size_t newline = pending_.find('\n');
      if (newline != std::string::npos) {
        line->assign(pending_, 0, newline);
        pending_.erase(0, newline + 1);
        return true;
      }
      if (at_end_) {
        if (pending_.empty()) return false;
        line->swap(pending_);
        pending_.clear();
        return true;
      }
      if (rt::ShutdownRequested()) return false;
      pollfd fd{STDIN_FILENO, POLLIN, 0};
      const int ready = ::poll(&fd, 1, 50);
      if (ready < 0 && errno != EINTR) return false;
      if (ready <= 0) {
        idle();
        continue;
      }
      char buffer[4096];
      const ssize_t n = ::read(STDIN_FILENO, buffer, sizeof buffer);
      if (n < 0 && (errno == EINTR || errno == EAGAIN)) continue;
      if (n <= 0) {
        at_end_ = true;
        continue;
      }
      pending_.append(buffer, static_cast<std::size_t>(n));
    }
  }

 private:
  std::string pending_;
  bool at_end_ = false;
};

std::vector<std::string> ReadScript(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw rt::ConfigError(path, 0, 0, "cannot read script '" + path + "'");
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

gs::ConsoleLimits LimitsOf(const flowindi::config::ConsoleConfig& c) {
  gs::ConsoleLimits limits;
  limits.max_lateral_flow_radps = c.max_lateral_flow_radps();
  limits.max_divergence_radps = c.max_divergence_radps();
  limits.min_landing_divergence_radps = c.min_landing_divergence_radps();
  limits.default_landing_divergence_radps = c.default_landing_divergence_radps();
  limits.default_wait_timeout_s = c.default_wait_timeout_s();
  limits.max_wait_timeout_s = c.max_wait_timeout_s();
  return limits;
}

void ValidateConsoleConfig(const flowindi::config::ConsoleConfig& c) {
  const auto require = [](bool ok, const std::string& message) {
    if (!ok) throw std::invalid_argument(message);
  };
  require(c.console_id().size() <= 15,
          "console.console_id must have at most 15 characters, got '" + c.console_id() + "'");
  require(
      c.status_period_s() >= 0.05 && c.status_period_s() <= 10.0,
      "console.status_period_s must be in [0.05, 10], got " + std::to_string(c.status_period_s()));
  require(
      c.link_timeout_s() >= 0.05 && c.link_timeout_s() <= 60.0,
      "console.link_timeout_s must be in [0.05, 60], got " + std::to_string(c.link_timeout_s()));
  require(c.history_size() <= 100000,
          "console.history_size must be in [0, 100000], got " + std::to_string(c.history_size()));
}

}  // namespace

int main(int argc, char** argv) {
  rt::InstallShutdownHandling();
  rt::NodeApp app(
      "flowindi_console",
      "The operator's setpoint console: arm, hover, land at a constant divergence, track a flow "
      "vector, abort, and watch mode, flow against setpoint, diag(G-dagger) and link health on a "
      "live status line. Interactive with line editing, history (Up/Down, Ctrl-R) and tab "
      "completion; 'help' inside lists the commands.\n\nScripted: --script FILE or --execute "
      "CMD runs commands in order (the whole script is checked first) and exits 0 if all "
      "succeed, 1 at the first failure (a rejected value, a wait that timed out). Example:\n"
      "  flowindi_console --execute 'wait link timeout 10' --execute 'land -0.1' "
      "--execute 'wait mode touchdown timeout 90'\nWith stdin not a terminal, lines are read "
      "from it; the exit status is 1 if any line failed.");
  std::string script_path;
  std::vector<std::string> execute;
  bool no_status_line = false;
  std::string console_id_cli;
  double deliver_timeout_s = 5.0;
  double schedule_lead_s = 0.5;
  bool backup = false;
  app.cli().add_option("--script", script_path, "Run the commands of this file, then exit");
  app.cli().add_option("-e,--execute", execute,
                       "Run this command (repeatable, in order), then exit");
  app.cli().add_flag("--no-status-line", no_status_line, "Interactive: no live status line");
  app.cli().add_flag("--backup", backup,
                     "Backup console: its setpoints take effect only once the primary console's "
                     "liveliness is lost (control/setpoint ownership strength 50, primary 100)");
  app.cli().add_option("--console-id", console_id_cli,
                       "Setpoint.source of this console (<= 15 chars)");
  app.cli()
      .add_option("--deliver-timeout", deliver_timeout_s,
                  "Scripted: seconds to wait at the end until matched controllers acknowledged "
                  "the last setpoint (default 5)")
      ->check(CLI::Range(0.0, 600.0));
  app.cli()
      .add_option("--schedule-lead", schedule_lead_s,
                  "With --sim-time: simulated seconds ahead of its time that 'at t CMD' is sent "
                  "(default 0.5); the controller holds it until the frame at t")
      ->check(CLI::Range(0.0, 60.0));
  return app.Run(argc, argv, [&] {
    auto cfg = rt::LoadNodeConfig<flowindi::config::GroundStationConfig>(app, "ground_station");
    flowindi::config::ConsoleConfig console = cfg.config.console();
    if (!console_id_cli.empty()) console.set_console_id(console_id_cli);
    const gs::ConsoleLimits limits = LimitsOf(console);
    try {
      limits.Validate();
      ValidateConsoleConfig(console);
    } catch (const std::invalid_argument& error) {
      throw rt::LocateValidationError(cfg.config, cfg.locations, "ground_station", error);
    }
    std::vector<std::string> script;
    std::string label = "--execute";
    if (!script_path.empty()) {
      script = ReadScript(script_path);
      label = script_path;
    }
    script.insert(script.end(), execute.begin(), execute.end());
    const bool scripted = !script_path.empty() || !execute.empty();
    const std::string source = console.console_id().empty()
                                   ? "console-" + std::to_string(::getpid())
                                   : console.console_id();

    rt::Node node("console", cfg.node);
    gs::ConsoleStatus status(console.link_timeout_s());
    // Scheduled setpoints go out ahead, several at once: a controller matching after them
    // must still get them all, in order.
    SetpointLink link(&node, source, &status,
                      cfg.node.use_sim_time() ? rt::kScheduledSetpointHistory : 1, backup);
    const auto now = [] { return rt::MonotonicClock().NowNs(); };
    auto telemetry = node.Subscribe<msgs::TelemetryPubSubType>(
        rt::topic::kControlTelemetry, [&](const msgs::Telemetry& t, const rt::SampleMeta&) {
          gs::TelemetryView view;
          view.mode = static_cast<gs::ControllerMode>(t.mode());
          view.flow_radps = t.flow_radps();
          view.setpoint_radps = t.setpoint_radps();
          view.effectiveness_inverse = t.effectiveness_inverse();
          view.fault_flags = t.fault_flags();
          view.dims = t.dims();
          view.estimator = t.estimator();
          view.armed = t.armed() != 0;
          status.OnTelemetry(view, now());
        });
    auto vehicle = node.Subscribe<msgs::VehicleStatusPubSubType>(
        rt::topic::kVehicleStatus, [&](const msgs::VehicleStatus& v, const rt::SampleMeta&) {
          gs::VehicleView view;
          view.armed = v.armed() != 0;
          view.landed = v.landed() != 0;
          view.failsafe = v.failsafe() != 0;
          view.link_ok = v.link_ok() != 0;
          view.crashed = v.crashed() != 0;
          view.impact_speed_mps = v.impact_speed_mps();
          view.sonar_height_m = v.sonar_height_m();
          status.OnVehicle(view, now());
        });
    auto flow = node.Subscribe<msgs::FlowStatePubSubType>(
        rt::topic::kFlowState, [&](const msgs::FlowState& f, const rt::SampleMeta&) {
          status.OnFlow({f.flow_radps(), f.valid() != 0}, now());
        });
    auto health = node.Subscribe<msgs::HealthPubSubType>(
        rt::topic::kHealth, [&](const msgs::Health& h, const rt::SampleMeta&) {
          status.OnHealth(FromChars(h.node()), {h.state(), FromChars(h.detail())}, now());
        });
    auto setpoints = node.Subscribe<msgs::SetpointPubSubType>(
        rt::topic::kControlSetpoint,
        [&](const msgs::Setpoint& s, const rt::SampleMeta& meta) { link.OnBusSetpoint(s, meta); });
    setpoints->OnLivelinessChanged([&](std::int32_t, std::int32_t lost_now) {
      if (lost_now > 0) link.OnLivelinessLost();
    });
    link.WatchWriters(setpoints.get());

    const bool interactive = !scripted && ::isatty(STDIN_FILENO) != 0;
    const bool show_status = interactive && !no_status_line && ::isatty(STDOUT_FILENO) != 0 &&
                             std::getenv("TERM") != nullptr &&
                             std::string(std::getenv("TERM")) != "dumb";
    gs::SessionEnvironment env;
    env.now_ns = now;
    // `sleep` counts the node's time: simulated seconds with --sim-time (a scripted mission
    // then flies the same whatever the simulator's pace), wall-clock seconds otherwise. Waits
    // and link freshness stay on the monotonic clock.
    const auto sleep_now = [&] { return node.clock().NowNs(); };
    env.sleep = [&](double seconds) {
      const std::int64_t until = sleep_now() + static_cast<std::int64_t>(seconds * 1e9);
      while (sleep_now() < until) {
        const double left =
            cfg.node.use_sim_time() ? 0.02 : static_cast<double>(until - sleep_now()) * 1e-9;
        if (rt::WaitForShutdown(std::chrono::duration<double>(std::min(left, 0.02)))) return false;
        link.Poll();
        if (g_interactive.status_line == nullptr || !g_interactive.status_line->enabled()) {
          PrintHealthAlerts(&status);
        }
        // An interactive `wait` keeps the status line live.
        if (g_interactive.status_line != nullptr) g_interactive.status_line->Tick(status, now());
      }
      return true;
    };
    // `at` counts simulation time with --sim-time (and schedules), else time since start.
    const std::int64_t started_ns = now();
    env.run_clock_ns = [&]() -> std::int64_t {
      return cfg.node.use_sim_time() ? sleep_now() : now() - started_ns;
    };
    env.schedule_at_stamp = cfg.node.use_sim_time();
    env.schedule_lead_s = schedule_lead_s;
    // The controller answers every flow state with telemetry, from the first frame on (also
    // idle, and in lockstep while frame 0 waits for the first setpoint), so a console that
    // starts into a flight hears its mode within moments of matching; one that hears nothing
    // within kFlightCheckWait_s finds no flight to replay into.
    env.flight_in_progress = [&]() -> std::string {
      constexpr double kFlightCheckWait_s = 1.0;
      const std::int64_t until = now() + static_cast<std::int64_t>(kFlightCheckWait_s * 1e9);
      while (!status.TelemetryFresh(now()) && now() < until) {
        if (rt::WaitForShutdown(std::chrono::milliseconds(10))) break;
      }
      return status.FlightInProgress(now());
    };
    gs::ConsoleSession session(limits, &status, &link, env, &std::cout, &std::cerr);
    node.SetHealth(rt::HealthState::kOk, scripted ? "scripted" : "interactive");

    if (scripted) {
      const bool ok = session.RunScript(script, label);
      PrintHealthAlerts(&status);
      if (session.sent_count() > 0 && !link.WaitDelivered(deliver_timeout_s) &&
          !rt::ShutdownRequested()) {
        std::cerr << "flowindi_console: no controller acknowledged the last setpoint within "
                  << deliver_timeout_s << " s\n";
      }
      return ok ? rt::kExitOk : rt::kExitFailure;
    }
    if (interactive) return RunInteractive(&session, &status, &link, console, show_status);
    bool any_failed = false;
    StdinLines input;
    const auto idle = [&] {
      link.Poll();
      PrintHealthAlerts(&status);
    };
    for (std::string line; input.Next(&line, idle);) {
      idle();
      const gs::LineOutcome outcome = session.Execute(line);
      if (outcome == gs::LineOutcome::kQuit) break;
      any_failed = any_failed || outcome == gs::LineOutcome::kError;
    }
    if (session.sent_count() > 0 && !link.WaitDelivered(deliver_timeout_s) &&
        !rt::ShutdownRequested()) {
      std::cerr << "flowindi_console: no controller acknowledged the last setpoint within "
                << deliver_timeout_s << " s\n";
    }
    return any_failed ? rt::kExitFailure : rt::kExitOk;
  });
}
