#include "proto/api_error.h"

#include <nlohmann/json.hpp>

namespace citypose::wire {

ApiError ApiError::InvalidArgument(std::string field, std::string reason, std::string message) {
  return Make(400, "INVALID_ARGUMENT", std::move(reason), std::move(message), std::move(field));
}

ApiError ApiError::Make(int http_code, std::string status, std::string reason, std::string message,
                        std::string field) {
  ApiError error;
  error.http_code = http_code;
  error.status = std::move(status);
  error.message = std::move(message);
  if (!reason.empty() || !field.empty()) {
    error.details.push_back({std::move(reason), std::move(field)});
  }
  return error;
}

std::string EstimatorReasonFor(const Status& status) {
  switch (status.code()) {
    case StatusCode::kFailedPrecondition:
      return "NO_MAP_COVERAGE";
    case StatusCode::kDeadlineExceeded:
      return "DEADLINE_EXCEEDED";
    case StatusCode::kCancelled:
      return "CLIENT_CLOSED_REQUEST";
    case StatusCode::kInvalidArgument:
      return "INVALID_QUERY";
    default:
      return "";
  }
}

ApiError ApiErrorFromStatus(const Status& status, std::string reason, std::string field) {
  int http_code = 500;
  std::string name = "INTERNAL";
  switch (status.code()) {
    case StatusCode::kOk:  // a caller bug: an OK status is not an error
    case StatusCode::kInternal:
    case StatusCode::kDataLoss:
      http_code = 500;
      name = status.code() == StatusCode::kDataLoss ? "DATA_LOSS" : "INTERNAL";
      break;
    case StatusCode::kInvalidArgument:
      http_code = 400;
      name = "INVALID_ARGUMENT";
      break;
    case StatusCode::kFailedPrecondition:
      http_code = 400;
      name = "FAILED_PRECONDITION";
      break;
    case StatusCode::kNotFound:
      http_code = 404;
      name = "NOT_FOUND";
      break;
    case StatusCode::kUnavailable:
      http_code = 503;
      name = "UNAVAILABLE";
      break;
    case StatusCode::kDeadlineExceeded:
      http_code = 504;
      name = "DEADLINE_EXCEEDED";
      break;
    case StatusCode::kCancelled:
      // nginx's "client closed request": only a client that has gone away gets it, so no
      // client ever reads it, but the access log and metrics say what happened.
      http_code = 499;
      name = "CANCELLED";
      break;
  }
  std::string message = status.message();
  if (message.empty()) message = std::string(StatusCodeName(status.code()));
  return ApiError::Make(http_code, std::move(name), std::move(reason), std::move(message),
                        std::move(field));
}

std::string WriteErrorJson(const ApiError& error) {
  nlohmann::json details = nlohmann::json::array();
  for (const ErrorDetail& detail : error.details) {
    nlohmann::json d = nlohmann::json::object();
    if (!detail.reason.empty()) d["reason"] = detail.reason;
    if (!detail.field.empty()) d["field"] = detail.field;
    details.push_back(std::move(d));
  }
  nlohmann::json body = {{"error",
                          {{"code", error.http_code},
                           {"status", error.status},
                           {"message", error.message},
                           {"details", std::move(details)}}}};
  // Replace invalid UTF-8 (a message may quote client bytes) instead of throwing.
  return body.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

}  // namespace citypose::wire
