# cairn-server configuration: every key is also a flag (--max-message-bytes
# for max_message_bytes); flags override this file; an unknown key stops the
# server. Defaults in server/config.h.
listen: 127.0.0.1:50051
# One machine: a SQLite file. A fleet: postgresql://cairn@db.example:5432/maps
# (several servers on one database; a hot standby serves read-only).
store: /var/lib/cairn/map.db
store_schema: cairn
# PostgreSQL: a call that hears nothing from the database for this long
# fails UNAVAILABLE (a stopped or unreachable database) instead of hanging.
store_silence_ms: 10000
follow_ms: 250
workers: 0
store_workers: 2
ingest_threads: 0
# Freed memory kept for reuse instead of handed back to the system and
# faulted in again by the next query (0: the C library's default).
keep_freed_mb: 512
max_queued_jobs: 64
max_concurrent_streams: 64
max_message_bytes: 16777216
max_points_per_cloud: 2000000
max_coordinate_m: 100000
max_translation_m: 10000000
shutdown_grace_s: 10
log_level: info
# Security (docs/OPERATIONS.md). Without TLS the server listens only on
# loopback unless insecure_plaintext is true. Empty paths: off.
insecure_plaintext: false
tls_cert: ""          # e.g. /etc/cairn/tls/server.pem
tls_key: ""           # e.g. /etc/cairn/tls/server.key
tls_client_ca: ""     # a CA bundle: client certificates required (mTLS)
tls_reload_s: 60
auth_token_key: ""    # HS256 secret file or PEM public key: calls then need a role
auth_issuer: ""
auth_leeway_s: 30
rate_limit_per_s: 0
rate_limit_burst: 20
reflection: true
health_listen: ""     # e.g. 0.0.0.0:8081: plaintext health for probes when TLS is on
# Operations: Prometheus /metrics on its own HTTP port; text or json logs.
metrics_listen: ""    # e.g. 0.0.0.0:9464
log_format: text
