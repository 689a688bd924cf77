// One caller at a time on a session or stream handle (C API, Python): a Session's
// arena and thread team, and a Stream's ring and queue, belong to the call running
// them. A second call meanwhile (another thread, or the stream's own on_pose callback
// re-entering) is refused at once, never left to corrupt a pose or wait forever on the
// team. A model is immutable and shared freely.
#ifndef IMUTEXT_DRIVERS_EXCLUSIVE_H
#define IMUTEXT_DRIVERS_EXCLUSIVE_H

#include <atomic>
#include <string>

namespace imutext {

// The rule, for the messages of every front end.
inline std::string busy_message(const std::string& call, const char* what) {
  return call + ": the " + what +
         " is in use by another call: a session or stream is used by one thread at a time, and not from inside "
         "its own on_pose callback; give each thread its own (a model is shared freely)";
}

// Held for the duration of one call; `held()` is false when another call holds the flag.
class ExclusiveCall {
 public:
  explicit ExclusiveCall(std::atomic<bool>& busy)
      : busy_(busy), held_(!busy.exchange(true, std::memory_order_acquire)) {}
  ~ExclusiveCall() {
    if (held_) busy_.store(false, std::memory_order_release);
  }
  ExclusiveCall(const ExclusiveCall&) = delete;
  ExclusiveCall& operator=(const ExclusiveCall&) = delete;
  bool held() const { return held_; }

 private:
  std::atomic<bool>& busy_;
  bool held_;
};

}  // namespace imutext

#endif  // IMUTEXT_DRIVERS_EXCLUSIVE_H
