// Allocation counting for test executables: replaces every global operator new / delete and,
// on glibc outside sanitizer builds, interposes the C allocation functions. Counting is off
// except inside countAllocations(f); the replacements forward to the normal allocator.
//
// Defines non-inline replacement functions: include it from exactly one source file of a test
// executable.
#pragma once

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstddef>
#include <cstdlib>
#include <new>

// GCC 12 reports free() of what the replaced operator new returned as a mismatch wherever it
// inlines the pair (std::allocator), so the warning is off for the including file.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif

namespace {
std::atomic<long> g_allocations{0};
std::atomic<bool> g_counting{false};
inline void countAllocation() {
  if (g_counting.load(std::memory_order_relaxed))
    g_allocations.fetch_add(1, std::memory_order_relaxed);
}
void* allocateOrThrow(std::size_t n) {
  countAllocation();
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* allocateAlignedOrThrow(std::size_t n, std::size_t a) {
  countAllocation();
  const std::size_t r = (std::max<std::size_t>(n, 1) + a - 1) / a * a;
  if (void* p = std::aligned_alloc(a, r)) return p;
  throw std::bad_alloc();
}
}  // namespace

void* operator new(std::size_t n) {
  return allocateOrThrow(n);
}
void* operator new[](std::size_t n) {
  return allocateOrThrow(n);
}
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  countAllocation();
  return std::malloc(n ? n : 1);
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  countAllocation();
  return std::malloc(n ? n : 1);
}
void* operator new(std::size_t n, std::align_val_t a) {
  return allocateAlignedOrThrow(n, std::size_t(a));
}
void* operator new[](std::size_t n, std::align_val_t a) {
  return allocateAlignedOrThrow(n, std::size_t(a));
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete[](void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::size_t) noexcept {
  std::free(p);
}
void operator delete(void* p, std::align_val_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::align_val_t) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t, std::align_val_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept {
  std::free(p);
}

// The C allocation functions too (f6d::AlignedBuffer and Image use std::aligned_alloc), by
// interposing them over glibc's; not under sanitizers, which own these symbols.
#if defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || \
    __has_feature(memory_sanitizer)
#define F6D_TEST_SANITIZED 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define F6D_TEST_SANITIZED 1
#endif
#if defined(__GLIBC__) && !defined(F6D_TEST_SANITIZED)
#define F6D_TEST_COUNTS_MALLOC 1
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void* malloc(std::size_t n) noexcept {
  countAllocation();
  return __libc_malloc(n);
}
void* calloc(std::size_t a, std::size_t b) noexcept {
  countAllocation();
  return __libc_calloc(a, b);
}
void* realloc(void* p, std::size_t n) noexcept {
  countAllocation();
  return __libc_realloc(p, n);
}
void* aligned_alloc(std::size_t a, std::size_t n) noexcept {
  countAllocation();
  return __libc_memalign(a, n);
}
void* memalign(std::size_t a, std::size_t n) noexcept {
  countAllocation();
  return __libc_memalign(a, n);
}
int posix_memalign(void** p, std::size_t a, std::size_t n) noexcept {
  countAllocation();
  *p = __libc_memalign(a, n);
  return *p ? 0 : ENOMEM;
}
}
#else
#define F6D_TEST_COUNTS_MALLOC 0
#endif

namespace f6d::test {
/// Allocations made, on any thread, while f() runs.
template <class F>
long countAllocations(F&& f) {
  const long before = g_allocations.load();
  g_counting.store(true);
  f();
  g_counting.store(false);
  return g_allocations.load() - before;
}
}  // namespace f6d::test
