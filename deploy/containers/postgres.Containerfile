# PostgreSQL 15 + PostGIS 3 for a Cairn fleet map, on Debian 12. The first
# start creates the cluster, the `cairn` role (password from
# CAIRN_DB_PASSWORD or the file named by CAIRN_DB_PASSWORD_FILE) and the
# `cairn` database with PostGIS; later starts reuse the data volume.
ARG BASE=docker.io/library/debian:bookworm-slim
FROM ${BASE}
RUN apt-get update -q \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends \
      postgresql-15 postgresql-15-postgis-3 \
 && rm -rf /var/lib/apt/lists/*
COPY scripts/postgres-entrypoint.sh /usr/local/bin/postgres-entrypoint.sh
ENV PGDATA=/var/lib/postgresql/data PATH=/usr/lib/postgresql/15/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
RUN mkdir -p "$PGDATA" && chown postgres:postgres "$PGDATA" && chmod 700 "$PGDATA"
USER postgres
VOLUME /var/lib/postgresql/data
EXPOSE 5432
HEALTHCHECK --interval=2s --timeout=3s --start-period=60s --retries=5 \
  CMD ["pg_isready", "-h", "127.0.0.1", "-p", "5432", "-U", "cairn", "-d", "cairn"]
STOPSIGNAL SIGINT
ENTRYPOINT ["postgres-entrypoint.sh"]
