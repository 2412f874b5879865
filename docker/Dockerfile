# Builds handd and handd-sim in a Rust image and runs them from a slim
# Debian image. (Not built in CI: the CI machines have no Docker engine.)
#   docker build -f docker/Dockerfile -t handd .
#   docker run --rm -p 7400:7400 -e HANDD_TOKEN=... handd     # the simulated hand
#   docker run --rm -i handd compute force < request.json
#   docker run --rm --entrypoint handd-sim handd experiment trace
FROM rust:1.95-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked --bins

FROM debian:bookworm-slim
RUN useradd --system --home /var/lib/handd --create-home handd
COPY --from=build /src/target/release/handd /usr/local/bin/handd
COPY --from=build /src/target/release/handd-sim /usr/local/bin/handd-sim
COPY --from=build /src/scenes /usr/share/handd/scenes
USER handd
ENV HANDD_DATA_DIR=/var/lib/handd
VOLUME /var/lib/handd
EXPOSE 7400
ENTRYPOINT ["/usr/local/bin/handd"]
# The daemon with the simulated hand. Inside a container it must listen on
# all interfaces, which handd allows only with a token: set HANDD_TOKEN.
CMD ["--listen", "0.0.0.0:7400"]
