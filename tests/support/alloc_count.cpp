// The allocation counter of tests/support/alloc_count.h: replaces every allocator entry point
// of the test binary with one that counts and forwards to glibc's own (__libc_*).
// Everything returned comes from glibc's heap, so glibc's free and every operator
// delete (all forwarded to free) release it.
#include "tests/support/alloc_count.h"

#include <cerrno>
#include <cstdlib>
#include <new>

namespace imutext::test {
std::atomic<bool> g_counting{false};
std::atomic<long> g_allocs{0};
std::atomic<long> g_bytes{0};
}  // namespace imutext::test

#if !defined(IMUTEXT_NO_ALLOC_COUNT)
extern "C" {
void* __libc_malloc(size_t);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void* __libc_memalign(size_t, size_t);
void* __libc_valloc(size_t);
void* __libc_pvalloc(size_t);
}

namespace {
inline void count(size_t n) {
  using namespace imutext::test;
  if (g_counting.load(std::memory_order_relaxed)) {
    g_allocs.fetch_add(1, std::memory_order_relaxed);
    g_bytes.fetch_add(static_cast<long>(n), std::memory_order_relaxed);
  }
}
void* checked(void* p) {
  if (!p) throw std::bad_alloc();
  return p;
}
void* aligned_new(size_t n, std::align_val_t a) { return __libc_memalign(static_cast<size_t>(a), n ? n : 1); }
}  // namespace

extern "C" {
void* malloc(size_t n) {
  count(n);
  return __libc_malloc(n);
}
void* calloc(size_t k, size_t n) {
  count(k * n);
  return __libc_calloc(k, n);
}
void* realloc(void* p, size_t n) {
  count(n);
  return __libc_realloc(p, n);
}
void* aligned_alloc(size_t a, size_t n) {
  count(n);
  return __libc_memalign(a, n);
}
void* memalign(size_t a, size_t n) {
  count(n);
  return __libc_memalign(a, n);
}
int posix_memalign(void** out, size_t a, size_t n) {
  if (a < sizeof(void*) || (a & (a - 1)) != 0) return EINVAL;
  count(n);
  void* p = __libc_memalign(a, n);
  if (!p && n) return ENOMEM;
  *out = p;
  return 0;
}
void* valloc(size_t n) {
  count(n);
  return __libc_valloc(n);
}
void* pvalloc(size_t n) {
  count(n);
  return __libc_pvalloc(n);
}
}  // extern "C"

void* operator new(size_t n) {
  count(n);
  return checked(__libc_malloc(n ? n : 1));
}
void* operator new[](size_t n) {
  count(n);
  return checked(__libc_malloc(n ? n : 1));
}
void* operator new(size_t n, const std::nothrow_t&) noexcept {
  count(n);
  return __libc_malloc(n ? n : 1);
}
void* operator new[](size_t n, const std::nothrow_t&) noexcept {
  count(n);
  return __libc_malloc(n ? n : 1);
}
void* operator new(size_t n, std::align_val_t a) {
  count(n);
  return checked(aligned_new(n, a));
}
void* operator new[](size_t n, std::align_val_t a) {
  count(n);
  return checked(aligned_new(n, a));
}
void* operator new(size_t n, std::align_val_t a, const std::nothrow_t&) noexcept {
  count(n);
  return aligned_new(n, a);
}
void* operator new[](size_t n, std::align_val_t a, const std::nothrow_t&) noexcept {
  count(n);
  return aligned_new(n, a);
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t, const std::nothrow_t&) noexcept { std::free(p); }
#endif  // !IMUTEXT_NO_ALLOC_COUNT
