#pragma once
// Force-included in the Emscripten build (cmake/emscripten-deps.cmake): Debian's
// Emscripten 3.1.6 ships libc++ 13, which lacks three C++17/20 pieces the library uses:
// std::bit_cast (the compiler's builtin is the same operation), and the floating-point
// std::from_chars (the CSV reader) and std::to_chars (config JSON). Those two are
// written on strtod / snprintf with from_chars' rules: no leading space or '+', no hex
// (after "0x" only the 0 is read), out of range (overflow, or a nonzero value that
// rounds to 0) is errc::result_out_of_range with the value untouched.
#include <version>
#if defined(_LIBCPP_VERSION) && _LIBCPP_VERSION < 14000
#include <bit>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <system_error>
#include <type_traits>
namespace std {
template <class To, class From>
requires(sizeof(To) == sizeof(From) && is_trivially_copyable_v<To> && is_trivially_copyable_v<From>) constexpr To
    bit_cast(const From& from) noexcept {
  return __builtin_bit_cast(To, from);
}

inline from_chars_result from_chars(const char* first, const char* last, double& value) {
  const char* p = first;
  if (p != last && *p == '-') ++p;
  if (p == last ||
      !(std::isdigit(static_cast<unsigned char>(*p)) || *p == '.' || *p == 'i' || *p == 'I' || *p == 'n' || *p == 'N'))
    return {first, errc::invalid_argument};
  string s(first, last);
  if (p + 1 < last && p[0] == '0' && (p[1] == 'x' || p[1] == 'X')) s.resize(static_cast<size_t>(p + 1 - first));
  char* end = nullptr;
  errno = 0;
  const double x = std::strtod(s.c_str(), &end);
  if (end == s.c_str()) return {first, errc::invalid_argument};
  const char* stop = first + (end - s.c_str());
  if (errno == ERANGE && (std::isinf(x) || x == 0)) return {stop, errc::result_out_of_range};
  value = x;
  return {stop, errc()};
}

// The shortest decimal that reads back as the same float.
inline to_chars_result to_chars(char* first, char* last, float value) {
  char buf[64];
  int n = 0;
  for (int digits = 1; digits <= 9; ++digits) {
    n = std::snprintf(buf, sizeof buf, "%.*g", digits, static_cast<double>(value));
    if (std::isnan(value) || std::strtof(buf, nullptr) == value) break;
  }
  if (n < 0 || n > last - first) return {last, errc::value_too_large};
  std::memcpy(first, buf, static_cast<size_t>(n));
  return {first + n, errc()};
}
}  // namespace std
#endif
