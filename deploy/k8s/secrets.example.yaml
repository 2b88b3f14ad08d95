# PLACEHOLDERS, NOT SECRETS: the Secrets the pods mount, with their key names. This file is NOT in
# kustomization.yaml on purpose (`kubectl apply -k` would overwrite the real secrets with these
# placeholders on every apply). Create the real ones once from files, e.g.:
#
#   kubectl -n placectl create secret generic placectl-tls-ca --from-file=ca.crt
#   kubectl -n placectl create secret generic placectl-tls-router --from-file=router.crt --from-file=router.key
#   kubectl -n placectl create secret generic placectl-zenoh-users --from-file=zenoh-users.txt
#   kubectl -n placectl create secret generic placectl-zenoh-passwords \
#     --from-file=gateway=zenoh-gateway-password --from-file=encoder=zenoh-encoder-password \
#     --from-file=learner=zenoh-learner-password --from-file=worker=zenoh-worker-password \
#     --from-file=web=zenoh-web-password
#   kubectl -n placectl create secret generic placectl-web --from-file=token=web-token   # openssl rand -hex 32
#   kubectl -n placectl create secret generic placectl-learner --from-file=checkpoint-key   # optional
#
# zenoh-users.txt has one `user:password` line per role (gateway, encoder, learner, worker, web,
# operator) and one per person using the CLI (deploy/zenoh/users.py writes both the line and the
# person's rules in router.json5); each zenoh-<role>-password file holds that role's password alone.
# See deploy/README.md.
apiVersion: v1
kind: Secret
metadata:
  name: placectl-tls-ca
  namespace: placectl
type: Opaque
stringData:
  ca.crt: "REPLACE with the PEM of the CA that signed router.crt"
---
apiVersion: v1
kind: Secret
metadata:
  name: placectl-tls-router
  namespace: placectl
type: Opaque
stringData:
  router.crt: "REPLACE with the router's PEM certificate (subjectAltName: placectl-router, ...)"
  router.key: "REPLACE with the router's PEM private key"
---
apiVersion: v1
kind: Secret
metadata:
  name: placectl-zenoh-users
  namespace: placectl
type: Opaque
stringData:
  zenoh-users.txt: "REPLACE with user:password lines for gateway, encoder, learner, worker, web, operator"
---
apiVersion: v1
kind: Secret
metadata:
  name: placectl-zenoh-passwords
  namespace: placectl
type: Opaque
stringData:
  gateway: "REPLACE with the gateway user's password"
  encoder: "REPLACE with the encoder user's password"
  learner: "REPLACE with the learner user's password"
  worker: "REPLACE with the worker user's password"
  web: "REPLACE with the web user's password (place-web)"
---
apiVersion: v1
kind: Secret
metadata:
  name: placectl-web
  namespace: placectl
type: Opaque
stringData:
  token: "REPLACE with place-web's bearer token: one word of at least 16 characters (openssl rand -hex 32)"
---
apiVersion: v1
kind: Secret
metadata:
  name: placectl-learner
  namespace: placectl
type: Opaque
stringData:
  checkpoint-key: "REPLACE with a long random string, the same for every learner (optional Secret)"
