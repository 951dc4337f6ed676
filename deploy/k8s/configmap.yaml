# The server's configuration file, mounted at /etc/cairn (deployment.yaml).
# Exactly the keys of deploy/config/cairn-server.yaml: an unknown key stops
# the server (and fails tests/k8s_validate.sh). The server reads it once at
# start: after changing it, `kubectl rollout restart deployment/cairn-server`.
apiVersion: v1
kind: ConfigMap
metadata:
  name: cairn-server-config
  labels:
    app.kubernetes.io/name: cairn-server
data:
  cairn-server.yaml: |
    # All interfaces: the Service and the kubelet's probes reach the pod's IP.
    listen: 0.0.0.0:50051
    # No password here: libpq reads PGPASSWORD, set from the Secret cairn-postgres.
    store: postgresql://cairn@cairn-postgres:5432/cairn
    store_schema: cairn
    # A call that hears nothing from PostgreSQL this long fails UNAVAILABLE.
    store_silence_ms: 10000
    follow_ms: 250
    # 0 would mean one thread per core of the node, not of the pod's CPU
    # limit: keep this equal to resources.limits.cpu in deployment.yaml.
    workers: 2
    # The same for the threads that describe one ingest message's submaps.
    ingest_threads: 2
    # Freed memory kept for reuse (the resident size stays near its peak):
    # well inside resources.limits.memory in deployment.yaml.
    keep_freed_mb: 256
    max_queued_jobs: 64
    max_concurrent_streams: 64
    max_message_bytes: 16777216
    max_points_per_cloud: 2000000
    max_coordinate_m: 100000
    max_translation_m: 10000000
    # Below the pod's terminationGracePeriodSeconds (30).
    shutdown_grace_s: 10
    log_level: info
    # Plaintext inside the cluster (a mesh sidecar may add mTLS). For TLS in
    # the server itself: mount a certificate Secret, set tls_cert / tls_key,
    # and point the probes at health_listen (gRPC probes cannot speak TLS).
    insecure_plaintext: true
