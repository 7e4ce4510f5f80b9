# Every dependency comes from Debian 12 packages (scripts/install-deps.sh installs them).
find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV 4.6 REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(GeographicLib REQUIRED)
find_package(Boost 1.74 REQUIRED COMPONENTS program_options)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(Protobuf REQUIRED)
find_package(ZLIB REQUIRED)
find_package(EXPAT REQUIRED)
find_package(BZip2 REQUIRED)

# GeographicLib ships no imported target: wrap its variables in one.
add_library(citypose_geographiclib INTERFACE)
target_include_directories(citypose_geographiclib SYSTEM INTERFACE ${GeographicLib_INCLUDE_DIRS})
target_link_libraries(citypose_geographiclib INTERFACE ${GeographicLib_LIBRARIES})

# libosmium is header-only with no CMake package: link what its readers need.
find_path(OSMIUM_INCLUDE_DIR osmium/version.hpp REQUIRED)
add_library(citypose_osmium INTERFACE)
target_include_directories(citypose_osmium SYSTEM INTERFACE ${OSMIUM_INCLUDE_DIR})
target_link_libraries(citypose_osmium INTERFACE EXPAT::EXPAT ZLIB::ZLIB BZip2::BZip2 Threads::Threads)

if(CITYPOSE_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
if(CITYPOSE_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()
