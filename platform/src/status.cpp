#include "s2d/platform/status.hpp"

namespace s2d::platform {

const char* errc_name(Errc code) noexcept {
  switch (code) {
    case Errc::kOk: return "ok";
    case Errc::kInvalidArgument: return "invalid_argument";
    case Errc::kOutOfRange: return "out_of_range";
    case Errc::kCapacityExceeded: return "capacity_exceeded";
    case Errc::kNotFound: return "not_found";
    case Errc::kCorrupt: return "corrupt";
    case Errc::kUnavailable: return "unavailable";
    case Errc::kStale: return "stale";
    case Errc::kEndOfStream: return "end_of_stream";
    case Errc::kDeadlineMissed: return "deadline_missed";
    case Errc::kIoError: return "io_error";
    case Errc::kPermissionDenied: return "permission_denied";
    case Errc::kInternal: return "internal";
  }
  return "unknown";
}

}  // namespace s2d::platform
