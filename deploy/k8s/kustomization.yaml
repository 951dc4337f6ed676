# cairn-server on Kubernetes: a Kustomize base, namespace-neutral.
#   kubectl apply -k deploy/k8s          (into the current namespace)
# Overlays set the namespace, the image and the real Secret. The offline
# check (tests/k8s_validate.sh) renders this file itself and understands
# only `resources:` of plain files; anything else added here makes it fail
# until deploy/k8s/validate/validate.js learns it.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - configmap.yaml
  - secret.yaml
  - deployment.yaml
  - service.yaml
  - pdb.yaml
  - hpa.yaml
