# cairn-server: stateless pods over one shared PostgreSQL + PostGIS map
# (docs/DEPLOY.md). Each pod builds its in-memory index from the store at
# start and then follows the commits made through the others.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: cairn-server
  labels:
    app.kubernetes.io/name: cairn-server
spec:
  # No replicas: the HPA (hpa.yaml) owns the count (2 to 10), and a
  # replicas field here would reset it on every `kubectl apply`.
  selector:
    matchLabels:
      app.kubernetes.io/name: cairn-server
  strategy:
    type: RollingUpdate
    rollingUpdate:
      # A new pod must be ready (index built) before an old one goes.
      maxUnavailable: 0
      maxSurge: 1
  template:
    metadata:
      labels:
        app.kubernetes.io/name: cairn-server
    spec:
      # Above the server's shutdown_grace_s (10 s, configmap.yaml): on
      # SIGTERM it reports NOT_SERVING, stops taking calls, gives calls in
      # flight 10 s and exits; no preStop hook is needed.
      terminationGracePeriodSeconds: 30
      automountServiceAccountToken: false
      enableServiceLinks: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      # Spread over nodes (and zones where there are any), preferred, not
      # required: a one-node cluster still runs both replicas.
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: cairn-server
        - maxSkew: 1
          topologyKey: topology.kubernetes.io/zone
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: cairn-server
      containers:
        - name: cairn-server
          # Built by deploy/containers (scripts/build-images.sh); an overlay's
          # `images:` points it at a registry.
          image: localhost/cairn-server:latest
          imagePullPolicy: IfNotPresent
          args: ["--config", "/etc/cairn/cairn-server.yaml"]
          ports:
            - name: grpc
              containerPort: 50051
              protocol: TCP
          env:
            # libpq reads it; the store URL in the ConfigMap has no password.
            - name: PGPASSWORD
              valueFrom:
                secretKeyRef:
                  name: cairn-postgres
                  key: password
          # Native gRPC probes (grpc.health.v1, service ""): the server
          # reports NOT_SERVING until its index is built from the store,
          # SERVING after, NOT_SERVING again once it is shutting down.
          #
          # Start-up: up to 120 x 5 s = 600 s for the index build. A full
          # load of 10,000 submaps took 4.7 s on 2 cores (docs/RESULTS.md,
          # bench_fleet, PostgreSQL) and 6.4 s for 10,080 real submaps (below,
          # SQLite): about 100x headroom for slower stores and larger maps.
          startupProbe:
            grpc:
              port: 50051
            periodSeconds: 5
            timeoutSeconds: 2
            failureThreshold: 120
          readinessProbe:
            grpc:
              port: 50051
            periodSeconds: 5
            timeoutSeconds: 2
            failureThreshold: 2
          # Health is answered by gRPC's own threads, not the query workers,
          # so a pod busy with queries still answers; 3 misses in 30 s
          # mean a hung process.
          livenessProbe:
            grpc:
              port: 50051
            periodSeconds: 10
            timeoutSeconds: 5
            failureThreshold: 3
          # Measured on a 2-core machine, one cairn-server at a time on
          # loopback, SQLite store; VmHWM/VmRSS from /proc/PID/status, CPU as
          # utime+stime from /proc/PID/stat before and after the queries:
          #   cairn-sim generate --route <boreas 2021-08-05> --session-index 0 \
          #     --preset hdl64 --every-m 1 --max-distance-m 600 --out s1
          #   cairn-sim generate --route <boreas 2021-09-02> --origin-from <08-05> \
          #     --session-index 1 --preset os1-64 --every-m 10 --max-distance-m 600 --out s2
          #   cairn ingest s1 --session s1     (393 scans -> 120 submaps, 77.7k points each)
          #   cairn-server --store map.db; cairn localize s2   (58 scans; 1, 2, 4 at once)
          #   120 submaps: VmHWM 66 MiB idle, 105-110 MiB after 1 and 2 streams.
          #   10,080 submaps (the 120 copied 84 times 20 km apart with sqlite3):
          #     index built in 6.4 s; VmHWM 383 MiB idle, 423 MiB after 3 x 58
          #     queries, 435 MiB after 4 concurrent streams.
          #   CPU: 0.17-0.21 CPU-seconds a query; one stream uses 0.65-0.85 CPU.
          # Memory is ~66 MiB + ~32 KiB per submap, plus the geometry cache (at
          # most 256 submaps at 0.8 m voxels, ~0.4 MiB each: ~100-135 MiB when
          # full; computed from the submaps' voxel counts, not reached in the
          # runs), plus a second index while the index is rebuilt after a
          # DeleteSession (~320 MiB at 10k). Request: a 10k-submap map at
          # steady state; limit: that + a full cache + a rebuild (~810 MiB).
          # Larger maps: add ~32 MiB per 1,000 submaps to both. CPU limit 2 =
          # `workers: 2` in configmap.yaml; the HPA scales on the 1-CPU request.
          # The runs above were one-off; the rerunnable check is cairn-load
          # (docs/RESULTS.md, "Load and hostile input": 64 streams + 4 mappers
          # for 10 min, RSS 622 MiB with ~24,000 submaps, ~21 KiB a submap).
          resources:
            requests:
              cpu: "1"
              memory: 512Mi
            limits:
              cpu: "2"
              memory: 1Gi
          securityContext:
            runAsNonRoot: true
            runAsUser: 10001
            runAsGroup: 10001
            readOnlyRootFilesystem: true
            allowPrivilegeEscalation: false
            capabilities:
              drop: ["ALL"]
            seccompProfile:
              type: RuntimeDefault
          volumeMounts:
            - name: config
              mountPath: /etc/cairn
              readOnly: true
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: config
          configMap:
            name: cairn-server-config
            items:
              - key: cairn-server.yaml
                path: cairn-server.yaml
        - name: tmp
          emptyDir:
            sizeLimit: 64Mi
