# handd under Docker Compose (not built in CI: no Docker engine there).
#   HANDD_TOKEN=$(openssl rand -hex 16) docker compose -f docker/compose.yaml --profile sim up
#   HANDD_TOKEN=... docker compose -f docker/compose.yaml --profile hardware up
# Every request but GET /v1/health then needs "Authorization: Bearer $HANDD_TOKEN".
name: handd

x-handd: &handd
  build:
    context: ..
    dockerfile: docker/Dockerfile
  image: handd:latest
  restart: unless-stopped
  environment:
    HANDD_TOKEN: ${HANDD_TOKEN:?set HANDD_TOKEN (at least 16 characters)}
    RUST_LOG: ${RUST_LOG:-info}
  volumes:
    - handd-data:/var/lib/handd

services:
  # The simulated hand on the in-process bus, the default scene.
  sim:
    <<: *handd
    profiles: [sim]
    ports:
      - "127.0.0.1:7400:7400"
    command: ["--listen", "0.0.0.0:7400"]

  # A real hand on the host's can0: host networking so the container sees
  # the SocketCAN interface (bring it up on the host first:
  #   ip link set can0 up type can bitrate 1000000).
  hardware:
    <<: *handd
    profiles: [hardware]
    network_mode: host
    command: ["--listen", "127.0.0.1:7400", "--can", "${HANDD_CAN:-can0}"]

volumes:
  handd-data:
