#pragma once

// The HTTP side of the client: one blocking POST of a photo and its request to a citypose
// server's /v1/localize, as multipart/form-data (the image travels as raw bytes, a third
// smaller than base64 in JSON), and the GET of the buildings its overlay draws. Boost.Beast over
// plain TCP; TLS belongs to a proxy in front of the server (nginx in docker/), so only http:// URLs
// are accepted.

#include <string>
#include <string_view>

#include "core/base/status.h"

namespace citypose::client {

struct ServerUrl {
  std::string host;
  std::string port = "80";
  std::string path_prefix;  // "" or "/prefix" when the server sits under a path behind a proxy
};

// "http://host[:port][/prefix]"; a bare "host:port" means http. InvalidArgument otherwise.
StatusOr<ServerUrl> ParseServerUrl(std::string_view url);

struct LocalizeCallOptions {
  // The whole exchange (resolve, connect, upload, estimate, download) must end within this.
  int timeout_ms = 30000;
  std::string api_key;     // sent as "Authorization: Bearer KEY" when not empty
  std::string request_id;  // sent as X-Request-Id when not empty (the server echoes it)
};

struct HttpAnswer {
  int status = 0;
  std::string content_type;
  std::string request_id;   // the server's X-Request-Id
  std::string retry_after;  // on 503
  std::string body;
  double elapsed_ms = 0.0;
};

// POSTs `request_json` (the LocalizeRequest without its image) and `image` (JPEG or PNG bytes)
// to <url>/v1/localize. Any HTTP status is an answer; Unavailable when the server cannot be
// reached, DeadlineExceeded when the timeout passes, Internal for a malformed reply.
StatusOr<HttpAnswer> PostLocalize(const ServerUrl& url, std::string_view request_json,
                                  std::string_view image, std::string_view image_content_type,
                                  const LocalizeCallOptions& options);

// GETs <url>/v1/buildings round a point: the GeoJSON footprints with heights the overlay draws
// (proto/geojson_buildings.h reads them). Errors as PostLocalize's.
StatusOr<HttpAnswer> GetBuildings(const ServerUrl& url, double latitude_deg, double longitude_deg,
                                  double radius_m, const LocalizeCallOptions& options);

// The multipart/form-data body PostLocalize sends: part "request" (application/json) and part
// "image" (the photo, as file "photo.jpg"/"photo.png"). Exposed for tests.
std::string LocalizeMultipartBody(std::string_view request_json, std::string_view image,
                                  std::string_view image_content_type, std::string_view boundary);

}  // namespace citypose::client
