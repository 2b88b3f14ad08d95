#!/bin/sh
# Copy the Zenoh configs of deploy/zenoh/ into deploy/k8s/zenoh/, where kustomize's
# configMapGenerator can read them (kustomize refuses files outside the kustomization's directory).
# Run after editing any deploy/zenoh/*.json5; tests/test_deploy_files.py checks the copies are equal.
set -eu
here=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$here/zenoh"
for name in router client-gateway client-encoder client-learner client-worker client-operator client-web; do
  cp "$here/../zenoh/$name.json5" "$here/zenoh/$name.json5"
done
echo "sync-zenoh.sh: copied $(ls "$here/zenoh" | wc -l) files to $here/zenoh"
