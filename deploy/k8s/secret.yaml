# The PostgreSQL password of the role in the store URL (configmap.yaml),
# given to the server as PGPASSWORD. A template: operators replace
# "change-me", e.g. in an overlay with a kustomize secretGenerator
# (behavior: replace), or by dropping this file from the resources and
# creating the Secret out of band (kubectl create secret generic
# cairn-postgres --from-literal=password=...) or as a sealed secret.
apiVersion: v1
kind: Secret
metadata:
  name: cairn-postgres
  labels:
    app.kubernetes.io/name: cairn-server
type: Opaque
stringData:
  password: change-me
