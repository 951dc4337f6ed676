# Voluntary disruptions (node drains, upgrades) keep one server serving.
# Below the HPA's minReplicas (2), so a drain is never blocked for good.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: cairn-server
  labels:
    app.kubernetes.io/name: cairn-server
spec:
  minAvailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: cairn-server
