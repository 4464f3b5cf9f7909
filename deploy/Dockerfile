# starref-server image. Multi-stage: the build stage has the -dev packages and the
# compiler, the runtime stage only the shared libraries the two executables load.
#
#   scripts/container-base          # the local base image debian:bookworm-slim (no registry here)
#   buildah bud --layers --format docker --network=host \
#     --build-arg VERSION=0.1.0 -f deploy/Dockerfile -t starref-server:0.1.0 .
#
# --format docker: the OCI image format has no HEALTHCHECK (buildah drops it with a warning).
# --layers: keeps the apt-get layers between builds; the compile itself is incremental through
# the ccache cache mount below (buildah >= 1.24 supports RUN --mount=type=cache; the cache lives
# on the build host under /var/tmp/buildah-cache*, never in the image).
#
# Run (see docs/operations.md for every setting):
#   podman run --network=host starref-server:0.1.0 --listen 127.0.0.1:50051 --data-dir /data
#   podman run -p 50051:50051 -v starref-data:/data -v ./tokens:/run/secrets/tokens:ro \
#     starref-server:0.1.0 --insecure --tokens /run/secrets/tokens

########################################################################################## build
FROM debian:bookworm-slim AS build

# The build dependencies of scripts/install-deps, without the test, benchmark and fuzzing ones.
RUN apt-get update -qq \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
      build-essential cmake pkg-config ccache \
      liberfa-dev libgeographiclib-dev libeigen3-dev libabsl-dev \
      libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler \
      libsqlite3-dev libssl-dev libpq-dev \
      libboost1.81-dev prometheus-cpp-dev \
 && rm -rf /var/lib/apt/lists/*
# After the apt-get layer, so that it stays cached: `make container` prunes the untagged layers
# that carry this label (old builds' sources and objects) and nothing else on the host.
LABEL org.starref.image=build

WORKDIR /src
# Only what the build of starref-server and starref reads (the top-level CMakeLists adds tests/
# and bench/ only with STARREF_BUILD_TESTS / STARREF_BUILD_BENCH, both OFF here).
COPY CMakeLists.txt ./
COPY cmake/ cmake/
COPY core/ core/
COPY proto/ proto/
COPY formats/ formats/
COPY client/ client/
COPY server/ server/
COPY web/ web/

ARG JOBS=2
ENV CCACHE_DIR=/root/.cache/ccache CCACHE_MAXSIZE=2G
RUN --mount=type=cache,target=/root/.cache/ccache \
    cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DSTARREF_BUILD_TESTS=OFF -DSTARREF_BUILD_BENCH=OFF \
 && cmake --build build -j"${JOBS}" --target starref-server starref \
 && cmake --install build --prefix /opt/starref --strip \
 && ccache --show-stats | sed -n '1,6p'

######################################################################################## runtime
FROM debian:bookworm-slim

ARG VERSION=0.1.0
LABEL org.starref.image=server \
      org.opencontainers.image.title="starref-server" \
      org.opencontainers.image.description="INS attitude accuracy assessment against a star tracker (gRPC service)" \
      org.opencontainers.image.version="${VERSION}"

# The runtime libraries of `ldd starref-server starref` (Debian bookworm package names), libpq5
# for --store postgres://..., and CA certificates for TLS.
RUN apt-get update -qq \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
      ca-certificates \
      libabsl20220623 libc-ares2 liberfa1 libgeographiclib23 \
      libgrpc++1.51 libgrpc29 libprotobuf32 libre2-9 \
      libsqlite3-0 libssl3 libpq5 zlib1g \
      libprometheus-cpp-core1.0 \
      libjs-dygraphs \
 && rm -rf /var/lib/apt/lists/* /var/cache/apt/*.bin /var/log/apt /var/log/dpkg.log

COPY --from=build /opt/starref/bin/starref-server /opt/starref/bin/starref /usr/local/bin/
# The web pages, where the programs look for them: <bin>/../share/starref/web.
COPY --from=build /opt/starref/share/starref/web/ /usr/local/share/starref/web/
# Fail the build, not the first start, if a shared library is missing.
RUN if ldd /usr/local/bin/starref-server /usr/local/bin/starref | grep 'not found'; then exit 1; fi

# A fixed uid/gid, so that volumes and Kubernetes' runAsUser/fsGroup can be set to match.
RUN groupadd --gid 10001 starref \
 && useradd --uid 10001 --gid 10001 --home-dir /data --no-create-home --no-log-init --shell /usr/sbin/nologin starref \
 && mkdir -p /data && chown 10001:10001 /data && chmod 0750 /data
VOLUME /data

# Configuration: flags on the command line, or FLAGS_<flag> environment variables for the flags
# listed in --tryfromenv (Abseil: the value of FLAGS_listen is read as --listen=...). Abseil reads
# those variables where --tryfromenv stands, so the flags given after it (the container's
# command) override the environment, and the environment overrides the defaults set here:
#   built-in default < ENV below / podman run -e / Kubernetes env < command-line flags.
# An unset variable is skipped. Flag names here are written with underscores (data_dir).
ENV FLAGS_listen=0.0.0.0:50051 \
    FLAGS_data_dir=/data
# A listen address that is not loopback needs --tls-cert/--tls-key (or --insecure) and --tokens:
# the server refuses to start otherwise. For a quick try on the host's loopback:
#   podman run --network=host IMAGE --listen 127.0.0.1:50051

# 50051: gRPC. 8080: the HTTP/JSON API, /healthz, /readyz and /metrics, when FLAGS_http_listen
# (e.g. 0.0.0.0:8080) turns it on.
EXPOSE 50051 8080
# starref-server runs as PID 1 without an init: it blocks SIGTERM, SIGINT and SIGHUP in every
# thread and takes them with sigwait(), so the kernel's PID-1 rule (no default action for a
# signal without a handler) does not apply. SIGTERM drains: open streams end with UNAVAILABLE
# once what they sent is committed, running calls get --shutdown-grace-s [5], then it exits 0.
# SIGHUP re-reads --tokens. It starts no children, so there are no zombies to reap.
STOPSIGNAL SIGTERM

USER 10001:10001
WORKDIR /data

# grpc.health.v1, plaintext, on 127.0.0.1 and the port of FLAGS_listen [50051]. When --listen is
# given on the command line instead, or with TLS, say where and how to ask:
#   STARREF_HEALTH_SERVER=127.0.0.1:50999
#   STARREF_HEALTH_SERVER=localhost:50051 STARREF_HEALTH_FLAGS="--ca /run/secrets/ca.crt"
# (with TLS the server's certificate must name that host). podman runs health checks through
# systemd timers: on a host without systemd they run only with `podman healthcheck run NAME`.
# --start-period: recovery replays every stored active session before the server listens
# (about 16 s for 100 one-hour flights).
HEALTHCHECK --interval=15s --timeout=5s --start-period=60s --retries=3 \
  CMD starref health --server "${STARREF_HEALTH_SERVER:-127.0.0.1:${FLAGS_listen##*:}}" --call-deadline-s 3 \
      ${STARREF_HEALTH_FLAGS:-}

ENTRYPOINT ["starref-server", "--tryfromenv=listen,data_dir,store,sync,eop,tokens,tls_cert,tls_key,client_ca,insecure,replica_id,lease_s,default_deadline_s,max_sessions,max_store_mb,shutdown_grace_s,http_listen,http_cors_origin,http_max_body_mb"]
CMD []
