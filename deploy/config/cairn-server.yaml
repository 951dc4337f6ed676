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
max_queued_jobs: 64
max_concurrent_streams: 64
max_message_bytes: 16777216
max_points_per_cloud: 2000000
max_coordinate_m: 100000
max_translation_m: 10000000
shutdown_grace_s: 10
log_level: info
# learned_model: /usr/share/cairn/models/cairn-learned.safetensors
