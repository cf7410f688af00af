// What a flight of the flight launch file leaves, as the flight tests read it: the report's
// JSON figures and the truth log's rows.
#pragma once

#include <cmath>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "test_support.h"

namespace flowindi::testing {

// Every number that follows "key": in the JSON text, in order (arrays flattened).
inline std::vector<double> JsonNumbers(const std::string& json, const std::string& key) {
  std::vector<double> out;
  const std::regex pattern("\"" + key + "\": (\\[[^\\]]*\\]|-?[0-9.eE+-]+|null)");
  for (auto it = std::sregex_iterator(json.begin(), json.end(), pattern);
       it != std::sregex_iterator(); ++it) {
    const std::string value = (*it)[1];
    const std::regex number("-?[0-9.]+(?:[eE][+-]?[0-9]+)?|null");
    for (auto n = std::sregex_iterator(value.begin(), value.end(), number);
         n != std::sregex_iterator(); ++n) {
      out.push_back(n->str() == "null" ? std::nan("") : std::stod(n->str()));
    }
  }
  return out;
}

// The data rows of a truth log (its '#' header names the run), a frame the simulator sent
// again (frame 0, until answered) once.
inline std::vector<std::string> TruthRows(const std::string& path) {
  std::vector<std::string> rows;
  std::istringstream in(ReadFile(path));
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] == '#' || (!rows.empty() && rows.back() == line)) continue;
    rows.push_back(line);
  }
  return rows;
}

}  // namespace flowindi::testing
