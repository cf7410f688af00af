// A setpoint sink for the console session's unit tests: records what the session would publish.
#pragma once

#include <vector>

#include "flowindi/ground_station/console_session.h"

namespace flowindi::ground_station::testing {

class RecordingSink : public SetpointSink {
 public:
  bool Send(const SetpointRequest& request) override {
    sent.push_back(request);
    return true;
  }
  std::vector<SetpointRequest> sent;
};

}  // namespace flowindi::ground_station::testing
