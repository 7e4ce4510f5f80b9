# Warnings for every citypose target.
function(citypose_set_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor
                                           -Wcast-align -Wunused -Wold-style-cast)
  if(CITYPOSE_WERROR)
    # libosmium's area code trips a false -Wstringop-overread in Release (GCC 12).
    target_compile_options(${target} PRIVATE -Werror -Wno-error=stringop-overread)
  endif()
endfunction()

if(CITYPOSE_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "CITYPOSE_BUILD_FUZZERS needs clang (CC=clang CXX=clang++)")
  endif()
  # Coverage instrumentation for libFuzzer plus ASan/UBSan in every library the fuzzers link.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
elseif(CITYPOSE_SANITIZE STREQUAL "address")
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
elseif(CITYPOSE_SANITIZE STREQUAL "thread")
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()

# citypose_add_module(NAME DIR DEPS...): one static library per core module, built from every
# DIR/*.cc that is not a *_test.cc. Each DIR/x_test.cc beside it becomes a GoogleTest binary
# registered with ctest as "<module>/x_test" (e.g. map/tile_cache_test).
function(citypose_add_module name dir)
  cmake_parse_arguments(ARG "" "" "DEPS" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS ${dir}/*.cc)
  file(GLOB tests CONFIGURE_DEPENDS ${dir}/*_test.cc)
  if(tests)
    list(REMOVE_ITEM sources ${tests})
  endif()
  add_library(${name} STATIC ${sources})
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR})
  target_link_libraries(${name} PUBLIC ${ARG_DEPS})
  citypose_set_warnings(${name})
  if(CITYPOSE_BUILD_TESTS)
    get_filename_component(module ${dir} NAME)
    foreach(test_source ${tests})
      get_filename_component(test_name ${test_source} NAME_WE)
      set(target ${module}_${test_name})
      add_executable(${target} ${test_source})
      target_link_libraries(${target} PRIVATE ${name} GTest::gtest GTest::gtest_main GTest::gmock)
      target_compile_definitions(${target} PRIVATE
        CITYPOSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
        CITYPOSE_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
      citypose_set_warnings(${target})
      gtest_discover_tests(${target} TEST_PREFIX "${module}/${test_name}." DISCOVERY_TIMEOUT 60)
    endforeach()
  endif()
endfunction()
