# citypose-server image: Debian 12 build stage, slim runtime stage with only the shared
# libraries the server needs. Build from the repository root:
#   docker build -f docker/Dockerfile -t citypose .
FROM debian:12 AS build
WORKDIR /src
COPY scripts/install-deps.sh scripts/
RUN bash scripts/install-deps.sh
COPY . .
RUN cmake -S . -B /build -G Ninja -DCMAKE_BUILD_TYPE=Release -DCITYPOSE_BUILD_TESTS=OFF \
      -DCITYPOSE_BUILD_BENCHMARKS=OFF \
 && ninja -C /build citypose-server citypose-mapbuild \
 && /build/tools/citypose-mapbuild data/demo-city.osm /build/demo-city.citypack

FROM debian:12-slim
RUN apt-get update -q && apt-get install -y -q --no-install-recommends \
      libopencv-core406 libopencv-imgproc406 libopencv-imgcodecs406 libopencv-ximgproc406 \
      libopencv-ml406 libopencv-dnn406 libgeographiclib23 libboost-program-options1.74.0 \
      libprotobuf32 libexpat1 zlib1g libbz2-1.0 curl \
 && rm -rf /var/lib/apt/lists/*
COPY --from=build /build/server/citypose-server /usr/local/bin/
COPY --from=build /build/demo-city.citypack /srv/citypose/map.citypack
COPY models/cnn_segmenter.onnx /srv/citypose/cnn_segmenter.onnx
USER nobody
EXPOSE 8080
HEALTHCHECK --interval=10s --timeout=2s CMD curl -fsS http://127.0.0.1:8080/healthz || exit 1
ENTRYPOINT ["citypose-server", "--listen", "0.0.0.0", "--port", "8080"]
CMD ["--map", "/srv/citypose/map.citypack", "--facade-model", "/srv/citypose/cnn_segmenter.onnx"]
