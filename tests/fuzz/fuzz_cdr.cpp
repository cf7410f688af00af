// Fuzz target: the CDR decoder of the log exporter and the MCAP/Foxglove image reads
// (ground_station/log/idl_schema.h), driven by the real IDL of every FlowINDI topic type. The
// first byte picks the type, the rest is a recorded payload (encapsulation header included).
// Checked: nothing crashes, a decode either fails with a reason or yields one cell per column,
// and the byte fields it finds lie inside the payload.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>
#include <string>
#include <vector>

#include "flowindi/ground_station/idl_schema.h"
#include "flowindi_msgs/idl_text.h"

namespace gs = flowindi::ground_station;

namespace {

void Check(bool ok) {
  if (!ok) std::abort();
}

struct Types {
  gs::IdlSchema schema;
  std::vector<const gs::StructSchema*> structs;
  Types() {
    for (const auto& source : flowindi_msgs::AllIdlSources())
      schema.Parse(source.text, source.file);
    for (const auto& source : flowindi_msgs::AllIdlSources()) {
      structs.push_back(schema.Find(source.type_name));
      Check(structs.back() != nullptr);
    }
  }
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const Types types;
  if (size < 1) return 0;
  const gs::StructSchema& type = *types.structs[data[0] % types.structs.size()];
  const std::span<const std::uint8_t> payload(data + 1, size - 1);
  std::vector<std::string> cells;
  std::string error;
  gs::CdrTableDecoder decoder(type, 64);
  if (decoder.Decode(payload, &cells, &error)) {
    Check(cells.size() == decoder.columns().size());
  } else {
    Check(!error.empty());
  }
  gs::CdrFields fields;
  if (fields.Parse(type, payload, &error)) {
    for (const char* name : {"data", "pixels", "image"}) {
      if (const auto bytes = fields.Bytes(name)) {
        Check(bytes->data() >= payload.data() &&
              bytes->data() + bytes->size() <= payload.data() + payload.size());
      }
    }
    fields.Integer("width");
    fields.Text("encoding");
  }
  return 0;
}
