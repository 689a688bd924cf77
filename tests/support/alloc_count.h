#pragma once
// Allocation counting for the zero-allocation tests (tests/support/alloc_count.cpp): every
// allocator entry point of this test binary (malloc, calloc, realloc, aligned_alloc,
// posix_memalign, memalign, valloc, pvalloc, and every replaceable operator new:
// plain, array, aligned, nothrow) counts the calls and bytes made while counting is
// on. Not in sanitizer builds: ASan/TSan own the allocator (memory from __libc_malloc
// freed through the sanitizer's free is a reported error), nor in the Emscripten build
// (no glibc), so there the overrides
// are left out, kAllocCounting is false and the tests report themselves skipped.
#include <atomic>
#include <cstddef>

#if defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
#define IMUTEXT_NO_ALLOC_COUNT 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__) || defined(IMUTEXT_SANITIZED)
#define IMUTEXT_NO_ALLOC_COUNT 1
#endif
#if defined(__EMSCRIPTEN__)  // no glibc (__libc_*) to forward to: the web build leaves them out too
#define IMUTEXT_NO_ALLOC_COUNT 1
#endif

namespace imutext::test {

#if defined(IMUTEXT_NO_ALLOC_COUNT)
inline constexpr bool kAllocCounting = false;
#else
inline constexpr bool kAllocCounting = true;
#endif

extern std::atomic<bool> g_counting;  // count while true
extern std::atomic<long> g_allocs;    // calls counted
extern std::atomic<long> g_bytes;     // bytes requested by the counted calls

// Counts the allocations made in its lifetime (counters reset at construction).
struct AllocCount {
  AllocCount() {
    g_allocs = 0, g_bytes = 0;
    g_counting = true;
  }
  ~AllocCount() { stop(); }
  void stop() { g_counting = false; }
  long calls() const { return g_allocs.load(); }
  long bytes() const { return g_bytes.load(); }
};

}  // namespace imutext::test
