# Queries are CPU-bound (0.17-0.21 CPU-seconds each, measured; see
# deployment.yaml): scale on CPU against the 1-CPU request. Needs the
# metrics API (metrics-server); without it the HPA still holds 2 replicas.
# A new pod serves only after building its index from the store, so scale
# down slowly: 5 minutes of lower load, then at most one pod a minute.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: cairn-server
  labels:
    app.kubernetes.io/name: cairn-server
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: cairn-server
  minReplicas: 2
  maxReplicas: 10
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    scaleDown:
      stabilizationWindowSeconds: 300
      policies:
        - type: Pods
          value: 1
          periodSeconds: 60
