# cairn-server: the server and the `cairn` CLI (health checks, admin) on
# Debian 12 with runtime libraries only, run as a non-root user.
# scripts/build-images.sh builds it FROM a debootstrapped base
# (--build-arg BASE=localhost/cairn-base:bookworm); plain `docker build`
# uses Debian's published image. The binaries come from scripts/build.sh on
# Debian 12 (the same libraries), staged in the build context's bin/.
ARG BASE=docker.io/library/debian:bookworm-slim
FROM ${BASE}
RUN apt-get update -q \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends \
      libgrpc++1.51 libprotobuf32 libdraco7 libpqxx-6.4 libsqlite3-0 libspdlog1.10 libfmt9 libyaml-cpp0.7 \
      libpcl-common1.13 libpcl-features1.13 libpcl-filters1.13 libpcl-kdtree1.13 libpcl-octree1.13 \
      libpcl-sample-consensus1.13 libpcl-search1.13 libgomp1 libjwt0 libcpp-httplib0.11 ca-certificates \
      libopencv-calib3d406 libopencv-features2d406 libjpeg62-turbo libpng16-16 libzstd1 \
 && rm -rf /var/lib/apt/lists/*
RUN useradd --no-log-init --uid 10001 --user-group --home-dir /var/lib/cairn --create-home --shell /usr/sbin/nologin cairn
COPY bin/cairn-server bin/cairn /usr/local/bin/
COPY config/cairn-server.yaml /etc/cairn/cairn-server.yaml
USER 10001
WORKDIR /var/lib/cairn
VOLUME /var/lib/cairn
EXPOSE 50051
# Docker-format health check (podman: --format docker); Kubernetes uses its
# native gRPC probes on the same health service instead.
HEALTHCHECK --interval=10s --timeout=5s --start-period=600s --retries=3 \
  CMD ["cairn", "--server", "127.0.0.1:50051", "--deadline-s", "3", "health"]
STOPSIGNAL SIGTERM
ENTRYPOINT ["cairn-server"]
CMD ["--config", "/etc/cairn/cairn-server.yaml"]
