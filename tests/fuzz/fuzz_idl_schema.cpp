// Fuzz target: the IDL parser of the log exporter (ground_station/log/idl_schema.h), which reads
// the IDL a log's header carries. Input: IDL text, optionally followed by a NUL and a CDR
// payload that is then decoded by every struct the text defined. Checked: nothing crashes, a
// text the parser refuses is reported only as std::invalid_argument, and a decoder's cells
// match its columns.
#include <cctype>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "flowindi/ground_station/idl_schema.h"

namespace gs = flowindi::ground_station;

namespace {

void Check(bool ok) {
  if (!ok) std::abort();
}

// The struct names a text defines, in the order the parser would see them ("a::b::T").
std::vector<std::string> StructNames(std::string_view text) {
  std::vector<std::string> names;
  std::vector<std::string> scope;
  std::size_t i = 0;
  auto word = [&]() {
    while (i < text.size() && (text[i] == ' ' || text[i] == '\n' || text[i] == '\t')) ++i;
    const std::size_t start = i;
    while (i < text.size() && (std::isalnum(static_cast<unsigned char>(text[i])) || text[i] == '_'))
      ++i;
    return std::string(text.substr(start, i - start));
  };
  while (i < text.size()) {
    const std::string w = word();
    if (w.empty()) {
      if (i == text.size()) break;
      if (text[i] == '}' && !scope.empty()) scope.pop_back();
      ++i;
      continue;
    }
    if (w == "module") {
      scope.push_back(word());
    } else if (w == "struct") {
      std::string name;
      for (const std::string& s : scope) {
        if (s != "{") name += s + "::";
      }
      names.push_back(name + word());
      scope.push_back("{");
    }
  }
  return names;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const char* bytes = reinterpret_cast<const char*>(data);
  const void* nul = std::memchr(bytes, '\0', size);
  const std::size_t text_size =
      nul ? static_cast<std::size_t>(static_cast<const char*>(nul) - bytes) : size;
  const std::string_view text(bytes, text_size);
  const std::span<const std::uint8_t> payload =
      nul ? std::span<const std::uint8_t>(data + text_size + 1, size - text_size - 1)
          : std::span<const std::uint8_t>();
  gs::IdlSchema schema;
  try {
    schema.Parse(text, "fuzz.idl");
  } catch (const std::invalid_argument&) {
    return 0;
  }
  for (const std::string& name : StructNames(text)) {
    const gs::StructSchema* type = schema.Find(name);
    if (type == nullptr) continue;
    gs::CdrTableDecoder decoder(*type, 64);
    std::vector<std::string> cells;
    std::string error;
    if (decoder.Decode(payload, &cells, &error)) Check(cells.size() == decoder.columns().size());
    gs::CdrFields fields;
    fields.Parse(*type, payload, &error);
  }
  return 0;
}
