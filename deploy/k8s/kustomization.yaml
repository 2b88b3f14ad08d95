# kubectl apply -k deploy/k8s   (after creating the Secrets, see secrets.example.yaml)
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization

namespace: placectl

labels:
  - pairs:
      app.kubernetes.io/part-of: placectl
    includeSelectors: false

resources:
  - namespace.yaml
  - router.yaml
  - gateway.yaml
  - encoder.yaml
  - learner.yaml
  - sim-worker.yaml
  - web.yaml

# The Zenoh configs as one ConfigMap; pods mount only their own file at
# /etc/placectl/zenoh/<name>.json5. The name gets a content hash, so editing a config rolls the pods.
# kustomize reads files below this directory only, so zenoh/ holds copies of ../zenoh/*.json5:
# refresh them with ./sync-zenoh.sh (tests/test_deploy_files.py fails when they differ).
configMapGenerator:
  - name: placectl-zenoh
    files:
      - zenoh/router.json5
      - zenoh/client-gateway.json5
      - zenoh/client-encoder.json5
      - zenoh/client-learner.json5
      - zenoh/client-worker.json5
      - zenoh/client-operator.json5
      - zenoh/client-web.json5

images:
  - name: placectl
    newName: placectl
    newTag: 0.1.0
