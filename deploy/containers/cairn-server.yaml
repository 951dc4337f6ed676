# cairn-server in a container: every key is also a flag; flags given to the
# container (compose `command:`, Kubernetes `args:`) override this file.
listen: 0.0.0.0:50051
# A SQLite file on the /var/lib/cairn volume; a fleet passes
# --store postgresql://cairn@HOST:5432/cairn with the password in PGPASSWORD.
store: /var/lib/cairn/map.db
store_schema: cairn
store_silence_ms: 10000
follow_ms: 250
workers: 0
max_queued_jobs: 64
max_concurrent_streams: 64
max_message_bytes: 16777216
shutdown_grace_s: 10
log_level: info
# Plaintext on the container network; for TLS mount certificates and set
# tls_cert / tls_key (and health_listen for probes that cannot speak TLS).
insecure_plaintext: true
