# syntax=docker/dockerfile:1
# lgsf job service. Build from the repository root:
#   docker build -f deploy/Dockerfile -t lgsf .
# (deploy/Dockerfile.dockerignore keeps target/ and data out of the context.)

# ---- build stage ------------------------------------------------------------
FROM rust:1.95-bookworm AS build
WORKDIR /src
COPY Cargo.toml Cargo.lock ./
COPY crates ./crates
COPY migrations ./migrations
COPY openapi.yaml ./
# The cache mounts keep the registry and target dir between builds; the binary is copied
# out of the mount so the next stage can see it.
RUN --mount=type=cache,target=/usr/local/cargo/registry \
    --mount=type=cache,target=/src/target \
    cargo build --release --locked -p lgsf \
 && install -Dm755 target/release/lgsf /out/lgsf

# ---- runtime stage ----------------------------------------------------------
FROM debian:bookworm-slim
# curl only serves the container health check.
RUN apt-get update \
 && apt-get install -y --no-install-recommends ca-certificates curl \
 && rm -rf /var/lib/apt/lists/* \
 && groupadd --system --gid 10001 lgsf \
 && useradd --system --uid 10001 --gid lgsf --home-dir /var/lib/lgsf --shell /usr/sbin/nologin lgsf \
 && install -d -o lgsf -g lgsf -m 0750 /var/lib/lgsf
COPY --from=build /out/lgsf /usr/local/bin/lgsf
COPY deploy/lgsf.toml /etc/lgsf/lgsf.toml

# Inside a container the service must listen on all interfaces; it then refuses to start
# without LGSF_API_TOKENS (or LGSF_INSECURE_PUBLIC=true behind a trusted proxy).
ENV LGSF_LISTEN=0.0.0.0:8080 \
    LGSF_DATA_DIR=/var/lib/lgsf \
    LGSF_CONFIG=/etc/lgsf/lgsf.toml \
    LGSF_LOG_FORMAT=json
USER lgsf:lgsf
VOLUME ["/var/lib/lgsf"]
EXPOSE 8080
# SIGTERM: stop claiming, wait shutdown_timeout for running fits, re-queue the rest.
STOPSIGNAL SIGTERM
HEALTHCHECK --interval=15s --timeout=3s --start-period=10s --retries=3 \
  CMD curl -fsS http://127.0.0.1:8080/health || exit 1
ENTRYPOINT ["/usr/local/bin/lgsf"]
CMD ["serve"]
