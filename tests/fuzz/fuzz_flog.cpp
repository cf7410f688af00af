// Fuzz target: the .flog reader (ground_station/log/log_file.h) on arbitrary file contents.
// The reader memory-maps a path, so each input is written to an in-memory file first. Checked:
// nothing crashes, damage is reported as problems (never thrown once the magic is there), and
// every record offset lies inside the file.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <string>

#include <sys/mman.h>

#include "flowindi/ground_station/log_file.h"

namespace {

void Check(bool ok) {
  if (!ok) std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const int fd = memfd_create("fuzz_flog", MFD_CLOEXEC);
  Check(fd >= 0);
  std::size_t written = 0;
  while (written < size) {
    const ssize_t n = ::write(fd, data + written, size - written);
    Check(n > 0);
    written += static_cast<std::size_t>(n);
  }
  const std::string path = "/proc/self/fd/" + std::to_string(fd);
  const bool has_magic = size >= flowindi::ground_station::kLogMagic.size() &&
                         std::string_view(reinterpret_cast<const char*>(data),
                                          flowindi::ground_station::kLogMagic.size()) ==
                             flowindi::ground_station::kLogMagic;
  try {
    flowindi::ground_station::LogReader reader(path);
    Check(has_magic);
    flowindi::log::LogRecord record;
    std::uint64_t offset = 0;
    std::uint64_t previous = 0;
    while (reader.Next(&record, &offset)) {
      Check(offset >= previous && offset < size);
      previous = offset;
    }
    for (const auto& problem : reader.problems()) {
      Check(problem.offset <= size);
      flowindi::ground_station::Describe(problem);
    }
  } catch (const std::runtime_error&) {
    Check(!has_magic);
  }
  ::close(fd);
  return 0;
}
