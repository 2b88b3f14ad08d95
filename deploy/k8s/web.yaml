# place-web: HTTP for people (REST API, live events, pages) on port 8750, logged in to the router as
# user web; towards the gateway it asks as each visitor's user (PLACE_WEB_TOKEN_FILE's USER TOKEN lines) where
# the router lets it (web's own keys, and those of people added with users.py --web).
# Stateless (the jobs and their events live in the gateway): more replicas are fine, each with its
# own per-client rate limit. It speaks plain HTTP: expose it through an Ingress or a proxy that
# terminates TLS (deploy/README.md, "place-web"), never as a bare NodePort/LoadBalancer.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: placectl-web
  labels:
    app.kubernetes.io/name: placectl
    app.kubernetes.io/component: web
spec:
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: placectl
      app.kubernetes.io/component: web
  template:
    metadata:
      labels:
        app.kubernetes.io/name: placectl
        app.kubernetes.io/component: web
    spec:
      automountServiceAccountToken: false
      enableServiceLinks: false
      # Open requests and event streams get up to 5 s, then the server closes.
      terminationGracePeriodSeconds: 15
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: web
          image: placectl
          imagePullPolicy: IfNotPresent
          # args, not command: the image's entrypoint (tini) stays PID 1.
          args: ["place-web"]
          env:
            - name: PLACE_ZENOH_CONFIG
              value: /etc/placectl/zenoh/client-web.json5
            - name: PLACE_ZENOH_CONNECT
              value: tls/placectl-router:7447
            - name: PLACE_ZENOH_CONNECT_TIMEOUT_S
              value: "30"
            - name: PLACE_ZENOH_USER
              value: web
            - name: PLACE_ZENOH_PASSWORD_FILE
              value: /etc/placectl/secrets/zenoh-password
            # Not loopback: place-web refuses to start without the token file; every request but
            # /healthz must carry "Authorization: Bearer <token>".
            - name: PLACE_WEB_LISTEN
              value: 0.0.0.0:8750
            - name: PLACE_WEB_TOKEN_FILE
              value: /etc/placectl/secrets/web-token
          ports:
            - name: http
              containerPort: 8750
              protocol: TCP
          # GET /healthz needs no token: 200 when the gateway answers place-web (as user web) within
          # 2 s, 503 otherwise. Readiness uses it (no traffic while the gateway is unreachable);
          # liveness only checks that the server accepts connections, so that a gateway outage does
          # not restart every place-web pod.
          readinessProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 10
            timeoutSeconds: 5
            failureThreshold: 3
          livenessProbe:
            tcpSocket:
              port: http
            initialDelaySeconds: 15
            periodSeconds: 10
            failureThreshold: 3
          resources:
            requests:
              cpu: 100m
              memory: 256Mi
            limits:
              cpu: "1"
              memory: 512Mi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: placectl-etc
              mountPath: /etc/placectl
              readOnly: true
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: tmp
          emptyDir: {}
        - name: placectl-etc
          projected:
            defaultMode: 0440
            sources:
              - configMap:
                  name: placectl-zenoh
                  items:
                    - key: client-web.json5
                      path: zenoh/client-web.json5
              - secret:
                  name: placectl-tls-ca
                  items:
                    - key: ca.crt
                      path: tls/ca.crt
              - secret:
                  name: placectl-zenoh-passwords
                  items:
                    - key: web
                      path: secrets/zenoh-password
              - secret:
                  name: placectl-web
                  items:
                    - key: token
                      path: secrets/web-token
---
# Inside the cluster only (ClusterIP): put an Ingress with TLS, or a TLS proxy, in front of it.
apiVersion: v1
kind: Service
metadata:
  name: placectl-web
  labels:
    app.kubernetes.io/name: placectl
    app.kubernetes.io/component: web
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: placectl
    app.kubernetes.io/component: web
  ports:
    - name: http
      port: 8750
      targetPort: http
      protocol: TCP
