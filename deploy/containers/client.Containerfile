# cairn-client: the integration test's client. The `cairn` CLI (from the
# server image), the simulator and the scenario script; its exit status is
# the test's verdict.
ARG SERVER_IMAGE=localhost/cairn-server:latest
FROM ${SERVER_IMAGE}
USER root
RUN apt-get update -q \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends libembree3-3 libtbb12 \
 && rm -rf /var/lib/apt/lists/*
COPY bin/cairn-sim /usr/local/bin/
COPY scripts/client-scenario.sh /usr/local/bin/client-scenario.sh
USER 10001
WORKDIR /var/lib/cairn
HEALTHCHECK NONE
ENTRYPOINT ["client-scenario.sh"]
CMD []
