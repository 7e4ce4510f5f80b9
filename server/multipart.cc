#include "server/multipart.h"

#include <algorithm>
#include <cctype>
#include <functional>

namespace citypose::server {
namespace {

std::string Lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

// Header parameters: `type; a=b; c="d \"e\""`. Calls `on_param(lower(name), value)`. Returns
// false on an unterminated quoted string.
bool ForEachParameter(std::string_view value,
                      const std::function<void(const std::string&, std::string)>& on_param) {
  size_t i = value.find(';');
  while (i != std::string_view::npos && i < value.size()) {
    ++i;  // past ';'
    while (i < value.size() && (value[i] == ' ' || value[i] == '\t')) ++i;
    const size_t eq = value.find('=', i);
    const size_t semi = value.find(';', i);
    if (eq == std::string_view::npos || (semi != std::string_view::npos && semi < eq)) {
      i = semi;  // a parameter without a value: skip it
      continue;
    }
    const std::string name = Lower(Trim(value.substr(i, eq - i)));
    size_t j = eq + 1;
    while (j < value.size() && (value[j] == ' ' || value[j] == '\t')) ++j;
    std::string param;
    if (j < value.size() && value[j] == '"') {
      ++j;
      bool closed = false;
      for (; j < value.size(); ++j) {
        if (value[j] == '\\' && j + 1 < value.size()) {
          param.push_back(value[++j]);
        } else if (value[j] == '"') {
          closed = true;
          ++j;
          break;
        } else {
          param.push_back(value[j]);
        }
      }
      if (!closed) return false;
      i = value.find(';', j);
    } else {
      const size_t end = value.find(';', j);
      param = std::string(Trim(value.substr(j, end == std::string_view::npos ? value.npos : end - j)));
      i = end;
    }
    on_param(name, std::move(param));
  }
  return true;
}

}  // namespace

std::string MediaType(std::string_view content_type) {
  const size_t semi = content_type.find(';');
  return Lower(Trim(content_type.substr(0, semi)));
}

std::optional<std::string> MultipartBoundary(std::string_view content_type) {
  if (MediaType(content_type) != "multipart/form-data") return std::nullopt;
  std::optional<std::string> boundary;
  const bool ok = ForEachParameter(content_type, [&](const std::string& name, std::string value) {
    if (name == "boundary") boundary = std::move(value);
  });
  if (!ok || !boundary || boundary->empty() || boundary->size() > 70) return std::nullopt;
  return boundary;
}

StatusOr<std::vector<MultipartPart>> ParseMultipart(std::string_view body,
                                                    std::string_view boundary,
                                                    const MultipartLimits& limits) {
  if (boundary.empty() || boundary.size() > 70) {
    return InvalidArgumentError("multipart boundary must be 1-70 characters");
  }
  const std::string dash_boundary = "--" + std::string(boundary);
  const std::string delimiter = "\r\n" + dash_boundary;
  // Boyer-Moore-Horspool: the image part is megabytes and the boundary tens of bytes.
  const std::boyer_moore_horspool_searcher searcher(delimiter.begin(), delimiter.end());
  auto find_delimiter = [&](size_t from) -> size_t {
    auto it = std::search(body.begin() + static_cast<std::ptrdiff_t>(from), body.end(), searcher);
    return it == body.end() ? std::string_view::npos
                            : static_cast<size_t>(it - body.begin());
  };

  // The first delimiter may open the body (no CRLF before it) or follow a preamble.
  size_t pos;
  if (body.starts_with(dash_boundary)) {
    pos = dash_boundary.size();
  } else {
    const size_t first = find_delimiter(0);
    if (first == std::string_view::npos) {
      return InvalidArgumentError("multipart body has no boundary delimiter");
    }
    pos = first + delimiter.size();
  }

  std::vector<MultipartPart> parts;
  while (true) {
    // After a delimiter: "--" closes the body; otherwise optional padding, then CRLF.
    if (body.substr(pos).starts_with("--")) break;
    while (pos < body.size() && (body[pos] == ' ' || body[pos] == '\t')) ++pos;
    if (!body.substr(pos).starts_with("\r\n")) {
      return InvalidArgumentError(pos >= body.size()
                                      ? "multipart body is truncated (no closing delimiter)"
                                      : "multipart delimiter is not followed by CRLF");
    }
    pos += 2;
    if (parts.size() >= limits.max_parts) {
      return InvalidArgumentError("multipart body has more than " +
                                  std::to_string(limits.max_parts) + " parts");
    }

    // Part headers, up to an empty line.
    const size_t headers_end = body.find("\r\n\r\n", pos);
    const bool no_headers = body.substr(pos).starts_with("\r\n");
    if (!no_headers && headers_end == std::string_view::npos) {
      return InvalidArgumentError("multipart part headers are not terminated");
    }
    const size_t header_block_end = no_headers ? pos : headers_end;
    if (header_block_end - pos > limits.max_part_header_bytes) {
      return InvalidArgumentError("multipart part headers exceed " +
                                  std::to_string(limits.max_part_header_bytes) + " bytes");
    }
    MultipartPart part;
    bool has_disposition = false;
    std::string_view headers = body.substr(pos, header_block_end - pos);
    while (!headers.empty()) {
      const size_t eol = headers.find("\r\n");
      const std::string_view line = headers.substr(0, eol);
      headers = eol == std::string_view::npos ? std::string_view() : headers.substr(eol + 2);
      const size_t colon = line.find(':');
      if (colon == std::string_view::npos) {
        return InvalidArgumentError("multipart part header without ':'");
      }
      const std::string name = Lower(Trim(line.substr(0, colon)));
      const std::string_view value = Trim(line.substr(colon + 1));
      if (name == "content-disposition") {
        if (MediaType(value) != "form-data") {
          return InvalidArgumentError("multipart part disposition must be form-data");
        }
        has_disposition = true;
        const bool ok = ForEachParameter(value, [&](const std::string& key, std::string v) {
          if (key == "name") part.name = std::move(v);
          if (key == "filename") part.filename = std::move(v);
        });
        if (!ok) return InvalidArgumentError("multipart Content-Disposition has an open quote");
      } else if (name == "content-type") {
        part.content_type = std::string(value);
      }
    }
    if (!has_disposition || part.name.empty()) {
      return InvalidArgumentError("multipart part without Content-Disposition name");
    }
    pos = header_block_end + (no_headers ? 2 : 4);

    const size_t end = find_delimiter(pos);
    if (end == std::string_view::npos) {
      return InvalidArgumentError("multipart body is truncated (no closing delimiter)");
    }
    part.body = body.substr(pos, end - pos);
    parts.push_back(std::move(part));
    pos = end + delimiter.size();
  }
  return parts;
}

}  // namespace citypose::server
