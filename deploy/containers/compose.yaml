# Two cairn-servers on one PostgreSQL + PostGIS map, for `podman-compose` or
# `docker compose` (images from scripts/build-images.sh):
#   CAIRN_DB_PASSWORD=... podman-compose -f deploy/containers/compose.yaml up -d
# Server A is published on the host's loopback at CAIRN_PORT (default
# 50051); server B only inside the network. compose.test.yaml adds the
# integration test's client (scripts/test-containers.sh).
name: cairn
services:
  postgres:
    image: localhost/cairn-postgres:15
    environment:
      CAIRN_DB_PASSWORD: ${CAIRN_DB_PASSWORD:?set CAIRN_DB_PASSWORD}
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-h", "127.0.0.1", "-p", "5432", "-U", "cairn", "-d", "cairn"]
      interval: 2s
      timeout: 3s
      retries: 30
  server-a:
    image: localhost/cairn-server:latest
    command: ["--config", "/etc/cairn/cairn-server.yaml", "--store", "postgresql://cairn@postgres:5432/cairn"]
    environment:
      PGPASSWORD: ${CAIRN_DB_PASSWORD:?set CAIRN_DB_PASSWORD}
    depends_on:
      postgres:
        condition: service_healthy
    # A server started before the database answers exits; it is restarted.
    restart: on-failure
    ports:
      - "127.0.0.1:${CAIRN_PORT:-50051}:50051"
  server-b:
    image: localhost/cairn-server:latest
    command: ["--config", "/etc/cairn/cairn-server.yaml", "--store", "postgresql://cairn@postgres:5432/cairn"]
    environment:
      PGPASSWORD: ${CAIRN_DB_PASSWORD:?set CAIRN_DB_PASSWORD}
    depends_on:
      postgres:
        condition: service_healthy
    restart: on-failure
volumes:
  pgdata:
