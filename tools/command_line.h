#pragma once

// The one way citypose's tools parse their flags: --help prints the options and exits 0; a
// usage error names the tool, prints the options and exits 2. Returns the exit code when the
// tool should stop now, nullopt when it should go on.

#include <boost/program_options.hpp>
#include <exception>
#include <iostream>
#include <optional>
#include <string_view>

namespace citypose::tools {

inline std::optional<int> ParseCommandLine(std::string_view tool, int argc, char** argv,
                                           const boost::program_options::options_description& desc,
                                           boost::program_options::variables_map* vm) {
  namespace po = boost::program_options;
  try {
    po::store(po::parse_command_line(argc, argv, desc), *vm);
    if (vm->count("help") != 0) {
      std::cout << desc << "\n";
      return 0;
    }
    po::notify(*vm);
  } catch (const std::exception& e) {
    std::cerr << tool << ": " << e.what() << "\n" << desc << "\n";
    return 2;
  }
  return std::nullopt;
}

}  // namespace citypose::tools
