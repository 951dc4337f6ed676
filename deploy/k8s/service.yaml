# gRPC sends every call of a client over one long-lived HTTP/2 connection,
# and a ClusterIP Service balances connections, not calls: one client sticks
# to one pod. Balance per call: a gRPC client with the round_robin policy
# on dns:///cairn-server-headless:50051 (the headless Service below lists
# every ready pod), or an L7 proxy (a service mesh, Envoy) in front of
# cairn-server. The ClusterIP Service is fine for low-rate clients and tools.
apiVersion: v1
kind: Service
metadata:
  name: cairn-server
  labels:
    app.kubernetes.io/name: cairn-server
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: cairn-server
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      protocol: TCP
      appProtocol: grpc
---
apiVersion: v1
kind: Service
metadata:
  name: cairn-server-headless
  labels:
    app.kubernetes.io/name: cairn-server
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: cairn-server
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      protocol: TCP
      appProtocol: grpc
