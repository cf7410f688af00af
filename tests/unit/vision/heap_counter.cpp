#include "heap_counter.h"

#include <dlfcn.h>
#include <execinfo.h>

#include <cstddef>
#include <cstring>

extern "C" {
void* __libc_malloc(std::size_t size);
void* __libc_calloc(std::size_t count, std::size_t size);
void* __libc_realloc(void* pointer, std::size_t size);
void* __libc_memalign(std::size_t alignment, std::size_t size);
void __libc_free(void* pointer);
}

namespace {

thread_local bool counting = false;
thread_local bool classify = false;
thread_local bool inside_hook = false;
thread_local flowindi::testing::HeapCounts counts;

bool StackPassesThroughOpenCv() {
  void* frames[48];
  const int depth = backtrace(frames, 48);
  for (int i = 2; i < depth; ++i) {
    Dl_info info;
    if (dladdr(frames[i], &info) != 0 && info.dli_fname != nullptr &&
        std::strstr(info.dli_fname, "libopencv_") != nullptr) {
      return true;
    }
  }
  return false;
}

[[maybe_unused]] void CountAllocation(std::size_t size) {
  if (!counting || inside_hook) return;
  inside_hook = true;
  ++counts.allocations;
  counts.bytes += size;
  if (classify) {
    if (StackPassesThroughOpenCv()) {
      ++counts.inside_opencv;
    } else {
      ++counts.outside_opencv;
    }
  }
  inside_hook = false;
}

}  // namespace

// Interposed only where malloc is glibc's (not in a sanitizer build: heap_counter.h).
#if !defined(__SANITIZE_ADDRESS__) && !defined(__SANITIZE_THREAD__)
extern "C" {

void* malloc(std::size_t size) {
  CountAllocation(size);
  return __libc_malloc(size);
}

void* calloc(std::size_t count, std::size_t size) {
  CountAllocation(count * size);
  return __libc_calloc(count, size);
}

void* realloc(void* pointer, std::size_t size) {
  CountAllocation(size);
  return __libc_realloc(pointer, size);
}

void* memalign(std::size_t alignment, std::size_t size) {
  CountAllocation(size);
  return __libc_memalign(alignment, size);
}

void* aligned_alloc(std::size_t alignment, std::size_t size) {
  CountAllocation(size);
  return __libc_memalign(alignment, size);
}

int posix_memalign(void** pointer, std::size_t alignment, std::size_t size) {
  CountAllocation(size);
  *pointer = __libc_memalign(alignment, size);
  return *pointer == nullptr ? 12 /* ENOMEM */ : 0;
}

void free(void* pointer) {
  if (counting && !inside_hook && pointer != nullptr) ++counts.frees;
  __libc_free(pointer);
}

}  // extern "C"
#endif

namespace flowindi::testing {

void HeapCounter::Start(bool with_classify) {
  if (with_classify) {
    // The first backtrace() loads the unwinder, which allocates: do it before counting.
    void* frames[4];
    backtrace(frames, 4);
  }
  counts = HeapCounts();
  classify = with_classify;
  counting = true;
}

HeapCounts HeapCounter::Stop() {
  counting = false;
  return counts;
}

}  // namespace flowindi::testing
