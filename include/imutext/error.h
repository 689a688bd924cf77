#pragma once
// The one exception type of the library. Messages name the file, tensor, shape or
// frame at fault; the C API (include/imutext/imutext.h) turns it into IMUTEXT_ERROR and the
// message into imutext_last_error().
#include <stdexcept>
#include <string>

namespace imutext {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

}  // namespace imutext
