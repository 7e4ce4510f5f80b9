# libFuzzer targets for everything that parses request or file bytes. Build with clang:
#   CC=clang CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DCITYPOSE_BUILD_FUZZERS=ON \
#     -DCITYPOSE_BUILD_TESTS=OFF -DCITYPOSE_BUILD_BENCHMARKS=OFF -DCITYPOSE_WERROR=OFF
#   ninja -C build-fuzz citypose-fuzz-localize-request && \
#     build-fuzz/tests/fuzz/citypose-fuzz-localize-request -max_total_time=60 proto/examples
# (the top-level CMakeLists adds -fsanitize=fuzzer-no-link,address,undefined to every target).
function(citypose_add_fuzzer name source)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE ${ARGN})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endfunction()

citypose_add_fuzzer(citypose-fuzz-localize-request localize_request_fuzzer.cc citypose_proto)
citypose_add_fuzzer(citypose-fuzz-image-header image_header_fuzzer.cc citypose_proto)
citypose_add_fuzzer(citypose-fuzz-multipart multipart_fuzzer.cc citypose_server_core)
citypose_add_fuzzer(citypose-fuzz-tile-decode tile_decode_fuzzer.cc citypose_map)
citypose_add_fuzzer(citypose-fuzz-photo-metadata photo_metadata_fuzzer.cc citypose_client)
