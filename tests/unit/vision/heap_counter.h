// Counts heap allocations made by the calling thread between Start() and Stop(), for the tests
// that the per-frame and per-step paths allocate nothing after warm-up (cf. Drake's
// LimitMalloc). Linking heap_counter.cpp into a test binary interposes malloc and friends for
// the whole process; counting is off unless a thread has started it.
//
// With classify, each allocation's call stack is walked, so allocations made inside OpenCV's
// own functions (scratch buffers that OpenCV allocates and frees within a call) are told apart
// from the rest. The walk is the unwinder's (backtrace()), so it needs unwind tables for the
// hooks themselves (-funwind-tables, which ARM's EHABI does not give nothrow functions by
// default). A walk that ends early, in a function without unwind tables, counts as outside
// OpenCV: a stack that cannot be read never passes as OpenCV's.
#pragma once

#include <cstdint>

namespace flowindi::testing {

struct HeapCounts {
  std::uint64_t allocations = 0;  // malloc, calloc, realloc, memalign, operator new...
  std::uint64_t frees = 0;
  std::uint64_t bytes = 0;           // requested by those allocations
  std::uint64_t inside_opencv = 0;   // with classify: stack passes through libopencv_*
  std::uint64_t outside_opencv = 0;  // with classify: all the others
};

class HeapCounter {
 public:
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  // A sanitizer build (deploy/test.sh --sanitize): the sanitizer's runtime owns malloc and
  // operator new, so nothing is interposed and nothing counted; the counting tests skip.
  static constexpr bool kAvailable = false;
#else
  static constexpr bool kAvailable = true;
#endif
  static constexpr const char* kWhyUnavailable =
      "heap counts need the normal build: the sanitizer's runtime owns malloc and operator new";
  static void Start(bool classify = false);
  static HeapCounts Stop();
};

}  // namespace flowindi::testing
