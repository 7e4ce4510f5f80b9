# libFuzzer targets for everything that parses request or file bytes. Build with clang:
#   CC=clang CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DCITYPOSE_BUILD_FUZZERS=ON \
#     -DCITYPOSE_BUILD_TESTS=OFF -DCITYPOSE_BUILD_BENCHMARKS=OFF -DCITYPOSE_WERROR=OFF
#   ninja -C build-fuzz citypose-fuzz-localize-request && \
#     build-fuzz/tests/fuzz/citypose-fuzz-localize-request -max_total_time=60 proto/examples
# (the top-level CMakeLists adds -fsanitize=fuzzer-no-link,address,undefined to every target).
# The photo-metadata fuzzer needs real EXIF to start from: libexif is not instrumented, so from
# a corpus without EXIF it never gets past "no EXIF" (proto/examples: 298 edges in 2 min). Seed
# it with the heads of the shared geotagged photos (nothing copied into the repository):
#   mkdir -p /tmp/photo-seeds /tmp/photo-corpus && for f in ../shared/data/photos/*/*.jpg; do
#     head -c 16384 "$f" > /tmp/photo-seeds/$(basename $(dirname "$f"))-$(basename "$f"); done
#   build-fuzz/tests/fuzz/citypose-fuzz-photo-metadata -max_len=16384 -max_total_time=180 \
#     /tmp/photo-corpus /tmp/photo-seeds
# (measured with six of them, Lund 01-05 and Berlin 01: 2876 edges, 1.0 M runs in 3 min, no
# crash).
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
