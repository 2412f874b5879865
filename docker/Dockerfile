# Builds handd in a Rust image and runs it from a slim Debian image.
#   docker build -f docker/Dockerfile -t handd .
#   docker run --rm -i handd compute force < request.json
FROM rust:1.95-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked --bin handd

FROM debian:bookworm-slim
COPY --from=build /src/target/release/handd /usr/local/bin/handd
ENTRYPOINT ["/usr/local/bin/handd"]
