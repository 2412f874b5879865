# Builds handd and handd-sim in a Rust image and runs them from a slim
# Debian image. (Not built in CI: the CI machines have no Docker engine.)
#   docker build -f docker/Dockerfile -t handd .
#   docker run --rm -i handd compute force < request.json
#   docker run --rm --entrypoint handd-sim handd experiment trace
FROM rust:1.95-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked --bins

FROM debian:bookworm-slim
COPY --from=build /src/target/release/handd /usr/local/bin/handd
COPY --from=build /src/target/release/handd-sim /usr/local/bin/handd-sim
COPY --from=build /src/scenes /usr/share/handd/scenes
ENTRYPOINT ["/usr/local/bin/handd"]
