// Fuzz target: the setpoint console's command language (ground_station/console), as typed or
// read from a mission script. Each input line is parsed; what parses is turned into the setpoint
// it would send and run through a session whose setpoints go to a recording sink. Checked:
// nothing crashes, a line is either a command or an error message, and every setpoint that
// would go out is finite and inside the console's limits.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <sstream>
#include <string_view>

#include "flowindi/ground_station/console_commands.h"
#include "flowindi/ground_station/console_session.h"
#include "flowindi/ground_station/console_status.h"

namespace gs = flowindi::ground_station;

namespace {

void Check(bool ok) {
  if (!ok) std::abort();
}

class CheckingSink final : public gs::SetpointSink {
 public:
  explicit CheckingSink(const gs::ConsoleLimits& limits) : limits_(limits) {}
  bool Send(const gs::SetpointRequest& request) override {
    for (const double v : request.flow_radps) Check(std::isfinite(v));
    Check(std::fabs(request.flow_radps[0]) <= limits_.max_lateral_flow_radps);
    Check(std::fabs(request.flow_radps[1]) <= limits_.max_lateral_flow_radps);
    Check(std::fabs(request.flow_radps[2]) <= limits_.max_divergence_radps);
    return true;
  }

 private:
  gs::ConsoleLimits limits_;
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const gs::ConsoleLimits limits;
  CheckingSink sink(limits);
  gs::ConsoleStatus status(1.0);
  std::int64_t now_ns = 0;
  gs::SessionEnvironment env;
  env.now_ns = [&] { return now_ns; };
  env.sleep = [&](double) { return false; };  // no waiting in a fuzzer: as if interrupted
  std::ostringstream out;
  std::ostringstream err;
  gs::ConsoleSession session(limits, &status, &sink, env, &out, &err);
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  std::size_t start = 0;
  while (start <= input.size()) {
    std::size_t end = input.find('\n', start);
    if (end == std::string_view::npos) end = input.size();
    const std::string_view line = input.substr(start, end - start);
    const gs::ParseResult parsed = gs::ParseCommand(line, limits);
    Check(parsed.command.has_value() != !parsed.error.empty());
    if (parsed.command) {
      const auto request = gs::ToSetpoint(*parsed.command, {0.0, 0.0, 0.0});
      if (request) {
        for (const double v : request->flow_radps) Check(std::isfinite(v));
      }
      if (session.Execute(line, "fuzz:1: ") == gs::LineOutcome::kQuit) break;
    }
    now_ns += 1'000'000;
    start = end + 1;
  }
  return 0;
}
