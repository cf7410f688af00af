// Fuzz target: PPRZLINK v2 bytes from the Paparazzi datalink (hal/pprzlink).
// The byte stream goes through the frame parser, every complete frame through the payload
// decoder of its message id, and the same bytes through the Paparazzi link's telemetry handling
// as datagrams. Checked: nothing crashes, a decoded frame re-encodes to the bytes it came from,
// and the link's state never holds a non-finite attitude or battery voltage.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>

#include "flowindi/hal/paparazzi_link.h"
#include "flowindi/hal/pprzlink.h"

namespace pprz = flowindi::hal::pprz;

namespace {

void Check(bool ok) {
  if (!ok) std::abort();
}

void DecodePayload(const pprz::Frame& frame) {
  const std::span<const std::uint8_t> p = frame.payload;
  switch (frame.header.message_id) {
    case pprz::kMsgAttitude: {
      pprz::Attitude m;
      pprz::Parse(p, &m);
      break;
    }
    case pprz::kMsgEnergy: {
      pprz::Energy m;
      pprz::Parse(p, &m);
      break;
    }
    case pprz::kMsgBodyRatesAccel: {
      pprz::BodyRatesAccel m;
      pprz::Parse(p, &m);
      break;
    }
    case pprz::kMsgRotorcraftFp: {
      pprz::RotorcraftFp m;
      pprz::Parse(p, &m);
      break;
    }
    case pprz::kMsgDesiredSetpoint: {
      pprz::DesiredSetpoint m;
      pprz::Parse(p, &m);
      break;
    }
    case pprz::kMsgEmergencyCmd: {
      pprz::EmergencyCmd m;
      pprz::Parse(p, &m);
      break;
    }
    default: break;
  }
}

// The frame re-encoded from its header and payload parses back to the same frame.
void CheckRoundTrip(const pprz::Frame& frame) {
  std::uint8_t buffer[pprz::kMaxFrame];
  const std::size_t length = pprz::EncodeFrame(frame.header, frame.payload, buffer);
  Check(length == frame.payload.size() + pprz::kOverhead + pprz::kHeader);
  pprz::Parser again;
  bool complete = false;
  for (std::size_t i = 0; i < length; ++i) complete = again.Push(buffer[i]);
  Check(complete && again.frame().payload.size() == frame.payload.size());
  for (std::size_t i = 0; i < frame.payload.size(); ++i) {
    Check(again.frame().payload[i] == frame.payload[i]);
  }
}

flowindi::hal::PaparazziLink& Link() {
  static flowindi::hal::PaparazziLink link([] {
    flowindi::hal::PaparazziOptions options;
    options.listen_address = "127.0.0.1";
    options.listen_port = 0;  // never read: the fuzzer hands datagrams to Receive()
    options.aircraft_id = 1;
    return options;
  }());
  return link;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  pprz::Parser parser;
  for (std::size_t i = 0; i < size; ++i) {
    if (!parser.Push(data[i])) continue;
    DecodePayload(parser.frame());
    CheckRoundTrip(parser.frame());
  }
  flowindi::hal::PaparazziLink& link = Link();
  link.Receive(std::span<const std::uint8_t>(data, size), 1'000'000'000);
  const flowindi::hal::AutopilotState state = link.State(1'000'000'000);
  Check(std::isfinite(state.battery_V));
  flowindi::hal::ImuSample samples[64];
  const std::size_t n = link.TakeImu(samples);
  for (std::size_t i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) {
      Check(std::isfinite(samples[i].gyro_radps[k]) && std::isfinite(samples[i].attitude_rad[k]));
    }
  }
  return 0;
}
