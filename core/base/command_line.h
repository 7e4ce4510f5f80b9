#pragma once

// The one way citypose's programs (tools/, the client) parse their flags: --help prints the
// options and exits 0; a usage error names the program, prints the options and exits 2. Returns
// the exit code when the program should stop now, nullopt when it should go on. Header-only:
// core's libraries do not link Boost.Program_options, the programs that include this do.

#include <boost/program_options.hpp>
#include <exception>
#include <iostream>
#include <optional>
#include <string_view>

namespace citypose {

namespace command_line_internal {

// Stores what `parse` returns, then answers --help and usage errors as above.
template <typename Parse>
std::optional<int> StoreAndCheck(std::string_view program,
                                 const boost::program_options::options_description& shown,
                                 boost::program_options::variables_map* vm, Parse parse) {
  try {
    boost::program_options::store(parse(), *vm);
    if (vm->count("help") != 0) {
      std::cout << shown << "\n";
      return 0;
    }
    boost::program_options::notify(*vm);
  } catch (const std::exception& e) {
    std::cerr << program << ": " << e.what() << "\n" << shown << "\n";
    return 2;
  }
  return std::nullopt;
}

}  // namespace command_line_internal

// Flags only.
inline std::optional<int> ParseCommandLine(std::string_view program, int argc, char** argv,
                                           const boost::program_options::options_description& desc,
                                           boost::program_options::variables_map* vm) {
  return command_line_internal::StoreAndCheck(program, desc, vm, [&] {
    return boost::program_options::parse_command_line(argc, argv, desc);
  });
}

// With positional arguments: `parsed` holds every option, `shown` the ones --help and a usage
// error print (a program may keep its positional names out of the list, as mapbuild does).
inline std::optional<int> ParseCommandLine(
    std::string_view program, int argc, char** argv,
    const boost::program_options::options_description& shown,
    const boost::program_options::options_description& parsed,
    const boost::program_options::positional_options_description& positional,
    boost::program_options::variables_map* vm) {
  return command_line_internal::StoreAndCheck(program, shown, vm, [&] {
    return boost::program_options::command_line_parser(argc, argv)
        .options(parsed)
        .positional(positional)
        .run();
  });
}

}  // namespace citypose
