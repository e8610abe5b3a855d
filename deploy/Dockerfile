# cpfloc-server on Debian 12. Build from the repository root:
#   docker build -f deploy/Dockerfile -t cpfloc-server .
# Run on a mounted model repository (<models>/<name>/<version>/model.cpfm); `cpfloc` (the tool,
# e.g. `cpfloc build`) is in the image too:
#   docker run --rm -p 50051:50051 -p 9464:9464 -v /srv/cpfloc/models:/models:ro cpfloc-server
# Reload after adding a version: docker kill --signal=HUP <container>
FROM debian:12 AS build
COPY scripts/install_deps.sh /tmp/install_deps.sh
RUN /tmp/install_deps.sh && rm -rf /var/lib/apt/lists/*
COPY . /src
RUN cmake -S /src -B /build -DCMAKE_BUILD_TYPE=Release -DCPFLOC_BUILD_TESTS=OFF \
      -DCPFLOC_BUILD_BENCHMARKS=OFF \
 && cmake --build /build --target cpfloc-server cpfloc -j"$(nproc)"

FROM debian:12
RUN apt-get update -qq \
 && apt-get install -y --no-install-recommends libgrpc++1.51 libprotobuf32 libyaml-cpp0.7 \
      libspdlog1.10 libfmt9 libsqlite3-0 \
      libopencv-core406 libopencv-imgproc406 libopencv-features2d406 libopencv-imgcodecs406 \
      libopencv-flann406 \
 && rm -rf /var/lib/apt/lists/*
COPY --from=build /build/server/cpfloc-server /build/src/tools/cpfloc /usr/local/bin/
COPY configs/server.yaml /etc/cpfloc/server.yaml.example
RUN useradd --system --no-create-home cpfloc
USER cpfloc
EXPOSE 50051 9464
# The server drains requests on SIGTERM (docker stop).
STOPSIGNAL SIGTERM
ENTRYPOINT ["/usr/local/bin/cpfloc-server"]
CMD ["--listen", "0.0.0.0:50051", "--metrics-listen", "0.0.0.0:9464", "--model-repository", "/models"]
