#!/usr/bin/env bash
# The Kubernetes base deploy/k8s, offline (no cluster, no kubectl):
# deploy/k8s/validate/validate.js renders it and checks every object against
# the kubernetes-models schemas (unknown keys included) and Cairn's rules.
# Then it proves the validator can fail: copies of the base with an unknown
# key, a wrong type, an unknown server config key, an unsupported
# kustomization field, an unknown apiVersion, a selector that matches no pod
# and a missing Secret must each be rejected, for that reason.
#   tests/k8s_validate.sh [SOURCE_DIR]
# The npm packages come from `npm ci` (scripts/setup.sh runs it; so does this
# script when they are missing). Exit 77 (skipped) when node is missing or
# they cannot be installed (offline), unless CAIRN_REQUIRE_K8S=1.
set -euo pipefail
SRC=${1:-$(cd "$(dirname "$0")/.." && pwd)}
K8S=$SRC/deploy/k8s
V=$K8S/validate
CONFIG=$SRC/deploy/config/cairn-server.yaml

skip() {
  if [ "${CAIRN_REQUIRE_K8S:-0}" = 1 ]; then
    echo "k8s_validate: FAIL: $* (CAIRN_REQUIRE_K8S=1)" >&2
    exit 1
  fi
  echo "k8s_validate: skipped: $*"
  exit 77
}

command -v node >/dev/null 2>&1 || skip "node not found (apt-get install nodejs npm)"
installed() {
  if command -v npm >/dev/null 2>&1; then
    npm ls --prefix "$V" --depth=0 >/dev/null 2>&1
  else
    (cd "$V" && node -e "require.resolve('kubernetes-models/package.json'); require.resolve('yaml')") >/dev/null 2>&1
  fi
}
if ! installed; then
  command -v npm >/dev/null 2>&1 || skip "npm not found and $V/node_modules is missing"
  echo "k8s_validate: npm ci --prefix $V"
  if ! npm ci --prefix "$V" --no-audit --no-fund --loglevel=error \
      --fetch-retries=1 --fetch-retry-mintimeout=2000 --fetch-retry-maxtimeout=10000 >&2; then
    skip "npm ci --prefix $V failed (offline?)"
  fi
fi

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fails=0
fail() { echo "k8s_validate: FAIL: $*" >&2; fails=$((fails + 1)); }

# The base itself passes.
if node "$V/validate.js" --base "$K8S" --server-config "$CONFIG"; then
  :
else
  fail "deploy/k8s does not validate (above)"
fi

# mutant NAME FILE EXPECTED SCRIPT: a copy of the base with SCRIPT (a sed
# script, or 'awk:PROGRAM') applied to FILE must be rejected with EXPECTED
# (a fixed string) in the validator's output.
mutant() {
  local name=$1 file=$2 expected=$3 script=$4
  local dir=$tmp/$name
  mkdir -p "$dir"
  cp "$K8S"/*.yaml "$dir/"
  if [[ $script == awk:* ]]; then
    awk "${script#awk:}" "$K8S/$file" >"$dir/$file"
  else
    sed -e "$script" "$K8S/$file" >"$dir/$file"
  fi
  if cmp -s "$K8S/$file" "$dir/$file"; then
    fail "$name: the mutation changed nothing in $file (update this test)"
    return
  fi
  local rc=0
  node "$V/validate.js" --base "$dir" --server-config "$CONFIG" >"$dir.out" 2>&1 || rc=$?
  if [ "$rc" -eq 0 ]; then
    fail "$name: the validator accepted it"
    cat "$dir.out" >&2
  elif [ "$rc" -ne 1 ]; then
    fail "$name: the validator could not run (exit $rc)"
    cat "$dir.out" >&2
  elif ! grep -qF -- "$expected" "$dir.out"; then
    fail "$name: rejected, but not with '$expected'"
    cat "$dir.out" >&2
  else
    echo "k8s_validate: self-test $name: rejected ($(grep -F -- "$expected" "$dir.out" | head -n 1 | sed 's/^ *//'))"
  fi
}

# (a) An unknown key: the schemas alone accept it.
mutant unknown-key deployment.yaml \
  'unknown key /spec/template/spec/containers/0/readinesProbe' \
  's/^\( *\)readinessProbe:/\1readinesProbe:/'
# (b) A wrong type.
mutant wrong-type deployment.yaml \
  'schema: /spec/replicas must be integer' \
  'awk:{ print } /^spec:$/ && !done { print "  replicas: \"two\""; done = 1 }'
# (c) A server config key that cairn-server would refuse.
mutant unknown-config-key configmap.yaml \
  "unknown key 'max_mesage_bytes'" \
  's/^\( *\)listen: .*/&\n\1max_mesage_bytes: 1048576/'
# (d) A kustomization field the renderer does not implement.
mutant kustomization-field kustomization.yaml \
  "'namePrefix' is not supported" \
  's/^resources:/namePrefix: test-\n&/'
# (e) An apiVersion kubernetes-models has no class for.
mutant unknown-api-version pdb.yaml \
  'unknown apiVersion/kind policy/v1beta3 PodDisruptionBudget' \
  's#^apiVersion: policy/v1$#apiVersion: policy/v1beta3#'
# (f) A Service that selects no pod.
mutant selector service.yaml \
  "matches no Deployment's pod labels" \
  'awk:{ print } /^  selector:$/ && !done { getline; print "    app.kubernetes.io/name: cairn-serve"; done = 1 }'
# (g) The Secret the Deployment reads is not there.
mutant missing-secret secret.yaml \
  "Secret 'cairn-postgres' is not in the base" \
  's/^  name: cairn-postgres$/  name: cairn-postgres-other/'

if [ "$fails" -ne 0 ]; then
  echo "k8s_validate: $fails check(s) failed" >&2
  exit 1
fi
echo "k8s_validate: ok"
