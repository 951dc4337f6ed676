# The containerized integration test's client, added to compose.yaml:
#   podman-compose -f compose.yaml -f compose.test.yaml up -d
# scripts/test-containers.sh runs it, kills server-a when the client says
# PHASE-1-DONE, and takes the client's exit status as the verdict.
services:
  client:
    image: localhost/cairn-client:latest
    environment:
      CAIRN_SERVER_A: server-a:50051
      CAIRN_SERVER_B: server-b:50051
    depends_on:
      - server-a
      - server-b
