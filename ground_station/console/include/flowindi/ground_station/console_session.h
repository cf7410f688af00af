// Runs console commands: validates, sends setpoints through a sink, waits on conditions.
// The same session serves the interactive console and scripts (no DDS in here).
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <ostream>
#include <string>
#include <string_view>
#include <vector>

#include "flowindi/ground_station/console_commands.h"
#include "flowindi/ground_station/console_status.h"

namespace flowindi::ground_station {

// Where setpoints go (the DDS writer in the node, a recorder in tests).
class SetpointSink {
 public:
  virtual ~SetpointSink() = default;
  // False if the request could not be sent (reported as an error).
  virtual bool Send(const SetpointRequest& request) = 0;
};

struct SessionEnvironment {
  std::function<std::int64_t()> now_ns;       // monotonic time [ns]
  std::function<bool(double seconds)> sleep;  // false if interrupted (shutdown requested)
  // The clock `at` counts [ns], in the unit `sleep` waits: simulation time with --sim-time,
  // else time since the console started. Unset: `at` is refused.
  std::function<std::int64_t()> run_clock_ns;
  // Simulation time: `at t` is sent schedule_lead_s ahead (or at once if later), stamped to
  // take effect at t. Else it is sent at t and applies on arrival.
  bool schedule_at_stamp = false;
  double schedule_lead_s = 0.5;
  // Scripts whose first setpoint arms (a mission from its start): called before that one is
  // sent; waits (briefly) to hear the vehicle, and returns what shows a flight already in
  // progress ("controller mode land"), or empty. A console restarted in flight must not replay
  // its mission (re-arm, re-send its first, stale setpoints): then it sends nothing and fails.
  // Unset: no check.
  std::function<std::string()> flight_in_progress;
};

enum class LineOutcome { kOk, kError, kQuit };

class ConsoleSession {
 public:
  ConsoleSession(const ConsoleLimits& limits, ConsoleStatus* status, SetpointSink* sink,
                 SessionEnvironment environment, std::ostream* out, std::ostream* err);

  // Parses and runs one line. Errors go to `err` prefixed with `where` ("script.txt:4: ").
  LineOutcome Execute(std::string_view line, std::string_view where = {});

  // Runs lines in order; stops at the first error or quit. True if none failed.
  bool RunScript(const std::vector<std::string>& lines, std::string_view label);

  std::uint64_t sent_count() const { return sent_; }

 private:
  LineOutcome Wait(const ConsoleCommand& command, std::string_view where);
  // For `at t`: waits until the command is due; false if interrupted. Sets *at_stamp_ns when
  // the setpoint is to be scheduled.
  bool WaitUntilDue(double at_s, std::string_view where, std::optional<std::int64_t>* at_stamp_ns);

  ConsoleLimits limits_;
  ConsoleStatus* status_;
  SetpointSink* sink_;
  SessionEnvironment env_;
  std::ostream* out_;
  std::ostream* err_;
  std::uint64_t sent_ = 0;
  bool in_script_ = false;
};

}  // namespace flowindi::ground_station
