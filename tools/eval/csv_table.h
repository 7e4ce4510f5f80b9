#pragma once

// A CSV file with a header row (RFC 4180: quoted fields may hold commas, quotes and line
// breaks), as citypose-eval writes eval.csv: what tools that post-process evaluation runs read.

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "core/base/status.h"

namespace citypose::eval {

struct CsvTable {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;  // each as long as the header

  // The column's index, or nullopt when the header lacks it.
  std::optional<size_t> Column(const std::string& name) const;
};

// InvalidArgument for an unterminated quote or a row with more fields than the header (rows with
// fewer are padded with empty fields: citypose-eval leaves unrun stages out that way).
StatusOr<CsvTable> ParseCsv(const std::string& text);
StatusOr<CsvTable> ReadCsvFile(const std::string& path);

}  // namespace citypose::eval
