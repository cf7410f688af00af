#include "flowindi/ground_station/console_session.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace flowindi::ground_station {
namespace {

std::string Vec(const std::array<double, 3>& v) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "[%g, %g, %g]", v[0], v[1], v[2]);
  return buffer;
}

}  // namespace

ConsoleSession::ConsoleSession(const ConsoleLimits& limits, ConsoleStatus* status,
                               SetpointSink* sink, SessionEnvironment environment,
                               std::ostream* out, std::ostream* err)
    : limits_(limits),
      status_(status),
      sink_(sink),
      env_(std::move(environment)),
      out_(out),
      err_(err) {}

LineOutcome ConsoleSession::Execute(std::string_view line, std::string_view where) {
  const ParseResult parsed = ParseCommand(line, limits_);
  if (!parsed.command) {
    *err_ << where << parsed.error << " (nothing sent)" << std::endl;
    return LineOutcome::kError;
  }
  const ConsoleCommand& command = *parsed.command;
  switch (command.kind) {
    case CommandKind::kEmpty: return LineOutcome::kOk;
    case CommandKind::kQuit: return LineOutcome::kQuit;
    case CommandKind::kHelp:
      *out_ << HelpText(command.help_topic) << std::flush;
      return LineOutcome::kOk;
    case CommandKind::kStatus:
      *out_ << status_->StatusReport(env_.now_ns()) << std::flush;
      return LineOutcome::kOk;
    case CommandKind::kSleep:
      if (!env_.sleep(command.value)) {
        *err_ << where << "sleep interrupted" << std::endl;
        return LineOutcome::kError;
      }
      return LineOutcome::kOk;
    case CommandKind::kWait: return Wait(command, where);
    default: break;
  }
  std::optional<std::int64_t> at_stamp_ns;
  if (command.at_s) {
    if (!env_.run_clock_ns) {
      *err_ << where << "at: this console has no run clock (nothing sent)" << std::endl;
      return LineOutcome::kError;
    }
    if (!WaitUntilDue(*command.at_s, where, &at_stamp_ns)) {
      *err_ << where << "at: interrupted (nothing sent)" << std::endl;
      return LineOutcome::kError;
    }
  }
  std::optional<SetpointRequest> request = ToSetpoint(command, status_->CurrentSetpoint());
  if (!request) return LineOutcome::kOk;
  request->at_stamp_ns = at_stamp_ns;
  // `set` changes one component of whatever is in force: check the whole vector again.
  const std::string error = CheckSetpoint(request->flow_radps, limits_);
  if (!error.empty()) {
    *err_ << where << error << " (nothing sent)" << std::endl;
    return LineOutcome::kError;
  }
  // A script whose first setpoint arms starts a mission: not into a flight in progress. (One
  // that only lands or changes theta* is an operator's command to a flying vehicle.)
  if (in_script_ && sent_ == 0 && request->mode_request == ModeRequest::kArm &&
      env_.flight_in_progress) {
    const std::string flying = env_.flight_in_progress();
    if (!flying.empty()) {
      *err_ << where << "the vehicle is already in flight (" << flying
            << "): this script starts a mission (it arms first), and a console restarted in "
               "flight does not replay one from its start (nothing sent; take over "
               "interactively)"
            << std::endl;
      return LineOutcome::kError;
    }
  }
  if (!sink_->Send(*request)) {
    *err_ << where << "could not send the setpoint (DDS refused it)" << std::endl;
    return LineOutcome::kError;
  }
  ++sent_;
  status_->OnSent(request->flow_radps);
  *out_ << "sent " << ModeRequestName(request->mode_request)
        << " theta* = " << Vec(request->flow_radps) << " rad/s";
  if (at_stamp_ns) {
    char at[48];
    std::snprintf(at, sizeof(at), ", to take effect at t = %.3f s", *command.at_s);
    *out_ << at;
  }
  *out_ << std::endl;
  return LineOutcome::kOk;
}

bool ConsoleSession::WaitUntilDue(double at_s, std::string_view where,
                                  std::optional<std::int64_t>* at_stamp_ns) {
  const auto at_ns = static_cast<std::int64_t>(std::llround(at_s * 1e9));
  const std::int64_t send_ns =
      env_.schedule_at_stamp
          ? at_ns - static_cast<std::int64_t>(std::llround(env_.schedule_lead_s * 1e9))
          : at_ns;
  // The clock may stand still (a simulation not yet started): sleep in slices and look again.
  for (std::int64_t now = env_.run_clock_ns(); now < send_ns; now = env_.run_clock_ns()) {
    if (!env_.sleep(std::min(0.05, static_cast<double>(send_ns - now) * 1e-9))) return false;
  }
  if (!env_.schedule_at_stamp) return true;
  const std::int64_t now = env_.run_clock_ns();
  if (now >= at_ns) {
    char late[96];
    std::snprintf(late, sizeof(late), "at %.3f: already at t = %.3f s, the setpoint applies late",
                  at_s, static_cast<double>(now) * 1e-9);
    *err_ << where << late << std::endl;
  }
  *at_stamp_ns = at_ns;
  return true;
}

LineOutcome ConsoleSession::Wait(const ConsoleCommand& command, std::string_view where) {
  const std::int64_t start = env_.now_ns();
  const auto timeout_ns = static_cast<std::int64_t>(command.timeout_s * 1e9);
  while (true) {
    const std::int64_t now = env_.now_ns();
    if (status_->Satisfied(command.condition, now)) {
      char elapsed[32];
      std::snprintf(elapsed, sizeof(elapsed), "%.2f", static_cast<double>(now - start) * 1e-9);
      *out_ << "wait " << Describe(command.condition) << ": reached after " << elapsed << " s"
            << std::endl;
      return LineOutcome::kOk;
    }
    if (now - start >= timeout_ns) {
      *err_ << where << "wait " << Describe(command.condition) << ": timed out after "
            << command.timeout_s << " s; status: " << status_->StatusLine(now) << std::endl;
      return LineOutcome::kError;
    }
    if (!env_.sleep(0.01)) {
      *err_ << where << "wait " << Describe(command.condition) << ": interrupted" << std::endl;
      return LineOutcome::kError;
    }
  }
}

bool ConsoleSession::RunScript(const std::vector<std::string>& lines, std::string_view label) {
  // The whole script is checked first: a typo on line 10 must not leave the vehicle halfway
  // through lines 1 to 9.
  bool all_valid = true;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const ParseResult parsed = ParseCommand(lines[i], limits_);
    if (!parsed.command) {
      *err_ << label << ":" << i + 1 << ": " << parsed.error << std::endl;
      all_valid = false;
    }
  }
  if (!all_valid) {
    *err_ << label << ": script rejected, nothing sent" << std::endl;
    return false;
  }
  in_script_ = true;
  struct ScriptEnd {
    bool* in_script;
    ~ScriptEnd() { *in_script = false; }
  } script_end{&in_script_};
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string where = std::string(label) + ":" + std::to_string(i + 1) + ": ";
    const ParseResult parsed = ParseCommand(lines[i], limits_);
    if (parsed.command && parsed.command->kind != CommandKind::kEmpty) {
      *out_ << "> " << lines[i] << std::endl;
    }
    const LineOutcome outcome = Execute(lines[i], where);
    if (outcome == LineOutcome::kError) return false;
    if (outcome == LineOutcome::kQuit) return true;
  }
  return true;
}

}  // namespace flowindi::ground_station
