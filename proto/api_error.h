#pragma once

// The one error shape of the wire contract (DESIGN.md §3, AIP-193):
//   {"error": {"code": 400, "status": "INVALID_ARGUMENT", "message": "...",
//              "details": [{"reason": "FIELD_OUT_OF_RANGE", "field": "sensor.latitude"}]}}
// Core reports failures as Status (no field paths, no HTTP); the codec and the server report
// ApiError, which says which request field is wrong and why, and which HTTP code answers it.

#include <optional>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include "core/base/status.h"

namespace citypose::wire {

struct ErrorDetail {
  std::string reason;  // UPPER_SNAKE_CASE, e.g. "FIELD_OUT_OF_RANGE"
  std::string field;   // lowerCamelCase path, e.g. "sensor.latitude"; empty: not about one field
};

struct ApiError {
  int http_code = 500;
  std::string status = "INTERNAL";  // google.rpc.Code name
  std::string message;
  std::vector<ErrorDetail> details;

  // 400 INVALID_ARGUMENT about one field (or none when `field` is empty).
  static ApiError InvalidArgument(std::string field, std::string reason, std::string message);
  static ApiError Make(int http_code, std::string status, std::string reason, std::string message,
                       std::string field = "");
};

// Maps a core Status to the HTTP answer of DESIGN.md §3: InvalidArgument and FailedPrecondition
// -> 400, DeadlineExceeded -> 504, Unavailable -> 503, Cancelled -> 499 (client closed; never
// seen by a client that is still there), NotFound -> 404, everything else -> 500. `reason` and
// `field`, when non-empty, become the one detail.
ApiError ApiErrorFromStatus(const Status& status, std::string reason = "", std::string field = "");

// The detail reason the estimator's refusals get (server and citypose-localize alike):
// FailedPrecondition NO_MAP_COVERAGE, DeadlineExceeded DEADLINE_EXCEEDED, Cancelled
// CLIENT_CLOSED_REQUEST, InvalidArgument INVALID_QUERY; empty for anything else.
std::string EstimatorReasonFor(const Status& status);

// The error body, one line of JSON.
std::string WriteErrorJson(const ApiError& error);

// A value or the ApiError that explains why there is none.
template <typename T>
class [[nodiscard]] ApiErrorOr {
 public:
  ApiErrorOr(T value) : value_(std::move(value)) {}         // NOLINT: implicit by design
  ApiErrorOr(ApiError error) : value_(std::move(error)) {}  // NOLINT: implicit by design

  bool ok() const { return value_.index() == 0; }
  const ApiError& error() const { return std::get<1>(value_); }
  const T& value() const& { return std::get<0>(value_); }
  T& value() & { return std::get<0>(value_); }
  T&& value() && { return std::get<0>(std::move(value_)); }
  const T* operator->() const { return &std::get<0>(value_); }
  T* operator->() { return &std::get<0>(value_); }
  const T& operator*() const& { return std::get<0>(value_); }
  T& operator*() & { return std::get<0>(value_); }

 private:
  std::variant<T, ApiError> value_;
};

}  // namespace citypose::wire
