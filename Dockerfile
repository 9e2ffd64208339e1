# syntax=docker/dockerfile:1
#
# The t2reward server image: a release build of `t2reward` on a distroless runtime,
# running as a non-root user.
#
#   docker build -t t2reward:0.1.0 .
#   docker run --rm -p 127.0.0.1:50051:50051 -p 127.0.0.1:9464:9464 t2reward:0.1.0
#
# Inside the container the server binds 0.0.0.0 (gRPC 50051, metrics 9464; see the ENV
# below), reads /etc/t2reward/t2reward.toml and loads its prompt templates from
# /etc/t2reward/prompts (a copy of crates/vlm/prompts/; mount a directory there to override
# templates file by file). Configuration keys are the file's, the T2REWARD_* environment
# and the `serve` flags; the VLM API key comes only from T2REWARD_VLM_API_KEY.

ARG RUST_VERSION=1.95
ARG CARGO_CHEF_VERSION=0.1.78

# --- Build tools: the Rust toolchain and cargo-chef, shared by the next two stages.
FROM docker.io/library/rust:${RUST_VERSION}-slim-bookworm AS chef
ARG CARGO_CHEF_VERSION
RUN cargo install --locked cargo-chef --version "${CARGO_CHEF_VERSION}"
WORKDIR /src

# --- The dependency recipe: changes only when a manifest or Cargo.lock changes.
FROM chef AS planner
COPY . .
RUN cargo chef prepare --recipe-path recipe.json --bin t2reward

# --- Dependencies first (a cached layer while only our sources change), then the binary.
FROM chef AS builder
COPY --from=planner /src/recipe.json recipe.json
RUN cargo chef cook --release --locked --recipe-path recipe.json --bin t2reward
COPY . .
RUN cargo build --release --locked --package t2reward-server --bin t2reward \
    && install -D --mode=0755 target/release/t2reward /out/t2reward

# --- Runtime: glibc and libgcc only, user nonroot (65532).
FROM gcr.io/distroless/cc-debian12:nonroot AS runtime
COPY --from=builder /out/t2reward /usr/local/bin/t2reward
COPY deploy/config/t2reward.toml /etc/t2reward/t2reward.toml
COPY crates/vlm/prompts/ /etc/t2reward/prompts/
# The environment beats the config file, so these hold whatever file is mounted or
# named; `serve --grpc-addr/--metrics-addr` (or `docker run -e`) still override them.
ENV T2REWARD_GRPC_ADDR=0.0.0.0:50051 \
    T2REWARD_METRICS_ADDR=0.0.0.0:9464 \
    T2REWARD_LOG_FORMAT=json
USER 65532:65532
EXPOSE 50051 9464
HEALTHCHECK --interval=10s --timeout=5s --start-period=5s --retries=3 \
    CMD ["/usr/local/bin/t2reward", "health", "--addr", "127.0.0.1:50051", "--timeout", "3s"]
ENTRYPOINT ["/usr/local/bin/t2reward"]
CMD ["serve", "--config", "/etc/t2reward/t2reward.toml"]
