# placectl on one Docker host: the Zenoh router (official eclipse/zenoh image), the gateway with its
# SQLite job store on a named volume, the encoder, a learner, N sim workers and place-web (HTTP on 8750).
#
#   docker build -f deploy/Dockerfile -t placectl:0.1.0 .          # from the repository root
#   deploy/zenoh/make-dev-certs.sh deploy/secrets                  # trial TLS only; see deploy/README.md
#   (write deploy/secrets/zenoh-users.txt and zenoh-<role>-password, see deploy/README.md)
#   docker compose -f deploy/docker-compose.yml up -d --scale sim-worker=8
#
# Every service logs in to the router over TLS (tls/placectl-router:7447) as its role's user with
# the password in /etc/placectl/secrets/zenoh-password (a compose secret); the router's access
# control (deploy/zenoh/router.json5) allows each role only its own keys. Zenoh configs are mounted
# from deploy/zenoh/ at /etc/placectl/zenoh/<name>.json5 as compose configs.
#
# Files compose reads, relative to this file: zenoh/*.json5, and ${PLACECTL_SECRETS:-./secrets}/
# (ca.crt, router.crt, router.key, zenoh-users.txt, zenoh-{gateway,encoder,learner,worker,web}-password,
# web-token).
# File secrets are bind mounts: the container user must be able to read them (the router runs as
# root; the placectl services as uid 10001, so their password files must be readable by 10001).

name: placectl

# Settings shared by the placectl services (YAML anchors; each service adds its own).
x-placectl-service: &placectl-service
  image: ${PLACECTL_IMAGE:-placectl:0.1.0}
  restart: unless-stopped
  # Nothing is written outside /tmp and the gateway's volume.
  read_only: true
  tmpfs:
    - /tmp
  cap_drop:
    - ALL
  security_opt:
    - no-new-privileges:true
  depends_on:
    placectl-router:
      condition: service_healthy
  # No healthcheck (place-web adds its own, on HTTP /healthz): no probe exists that the service's
  # own Zenoh user may run (access control lets it serve, not query itself), and a process check is
  # what the restart policy already does: a service exits (code 4) when it cannot reach the router
  # within PLACE_ZENOH_CONNECT_TIMEOUT_S.

x-placectl-env: &placectl-env
  PLACE_ZENOH_CONNECT: tls/placectl-router:7447
  PLACE_ZENOH_PASSWORD_FILE: /etc/placectl/secrets/zenoh-password
  PLACE_ZENOH_CONNECT_TIMEOUT_S: "30"

services:
  placectl-router:
    # The official zenohd image, the same Zenoh release as eclipse-zenoh in constraints.txt.
    image: eclipse/zenoh:1.10.2
    command: ["-c", "/etc/placectl/zenoh/router.json5"]
    restart: unless-stopped
    # Published so that sim workers on other machines (deploy/systemd/) can join this router.
    ports:
      - "7447:7447/tcp"
    environment:
      RUST_LOG: info
    configs:
      - source: zenoh-router
        target: /etc/placectl/zenoh/router.json5
    secrets:
      - source: tls-ca
        target: /etc/placectl/tls/ca.crt
      - source: tls-router-cert
        target: /etc/placectl/tls/router.crt
      - source: tls-router-key
        target: /etc/placectl/tls/router.key
      - source: zenoh-users
        target: /etc/placectl/secrets/zenoh-users.txt
    # A real check: is the TLS listener accepting connections (busybox nc in the alpine image)?
    healthcheck:
      test: ["CMD", "nc", "-z", "127.0.0.1", "7447"]
      interval: 10s
      timeout: 3s
      retries: 3
      start_period: 10s

  gateway:
    <<: *placectl-service
    command: ["place-gateway"]
    environment:
      <<: *placectl-env
      PLACE_ZENOH_CONFIG: /etc/placectl/zenoh/client-gateway.json5
      PLACE_ZENOH_USER: gateway
      PLACE_GATEWAY_DB: /var/lib/placectl/jobs.sqlite3
    volumes:
      - gateway-db:/var/lib/placectl
    configs:
      - source: zenoh-client-gateway
        target: /etc/placectl/zenoh/client-gateway.json5
    secrets:
      - source: tls-ca
        target: /etc/placectl/tls/ca.crt
      - source: zenoh-password-gateway
        target: /etc/placectl/secrets/zenoh-password
    # One gateway only: it owns the SQLite file (no second writer, no scaling).
    # Stop: it finishes the requests in progress (up to 30 s) and closes the store.
    stop_grace_period: 40s

  encoder:
    <<: *placectl-service
    command: ["place-encoder"]
    environment:
      <<: *placectl-env
      PLACE_ZENOH_CONFIG: /etc/placectl/zenoh/client-encoder.json5
      PLACE_ZENOH_USER: encoder
    configs:
      - source: zenoh-client-encoder
        target: /etc/placectl/zenoh/client-encoder.json5
    secrets:
      - source: tls-ca
        target: /etc/placectl/tls/ca.crt
      - source: zenoh-password-encoder
        target: /etc/placectl/secrets/zenoh-password
    stop_grace_period: 40s

  learner:
    <<: *placectl-service
    command: ["place-learner"]
    environment:
      <<: *placectl-env
      PLACE_ZENOH_CONFIG: /etc/placectl/zenoh/client-learner.json5
      PLACE_ZENOH_USER: learner
    configs:
      - source: zenoh-client-learner
        target: /etc/placectl/zenoh/client-learner.json5
    secrets:
      - source: tls-ca
        target: /etc/placectl/tls/ca.crt
      - source: zenoh-password-learner
        target: /etc/placectl/secrets/zenoh-password
    # Stop: it ends after the current iteration (the job resumes from its checkpoint elsewhere).
    stop_grace_period: 120s

  sim-worker:
    <<: *placectl-service
    command: ["place-sim-worker"]
    # Each replica is one MuJoCo process on one core; its id is <container hostname>-<pid>, unique
    # per replica. Scale with: docker compose up -d --scale sim-worker=8
    deploy:
      replicas: 2
      resources:
        limits:
          cpus: "1"
          memory: 1g
    environment:
      <<: *placectl-env
      PLACE_ZENOH_CONFIG: /etc/placectl/zenoh/client-worker.json5
      PLACE_ZENOH_USER: worker
    configs:
      - source: zenoh-client-worker
        target: /etc/placectl/zenoh/client-worker.json5
    secrets:
      - source: tls-ca
        target: /etc/placectl/tls/ca.crt
      - source: zenoh-password-worker
        target: /etc/placectl/secrets/zenoh-password
    # Stop: the rollout in progress finishes (at most 5 s), waiting requests are answered
    # "unavailable" and go to other workers.
    stop_grace_period: 15s

  web:
    <<: *placectl-service
    command: ["place-web"]
    # HTTP for people: the REST API, the live events and the pages, on port 8750 of this host.
    # place-web speaks plain HTTP: publish it to the world only behind a TLS-terminating reverse
    # proxy (deploy/README.md, "place-web"); "127.0.0.1:8750:8750" keeps it to this host.
    ports:
      - "8750:8750/tcp"
    environment:
      <<: *placectl-env
      PLACE_ZENOH_CONFIG: /etc/placectl/zenoh/client-web.json5
      PLACE_ZENOH_USER: web
      # Not loopback: place-web refuses to start without a token file (every request but
      # /healthz must carry "Authorization: Bearer <token>").
      PLACE_WEB_LISTEN: 0.0.0.0:8750
      PLACE_WEB_TOKEN_FILE: /etc/placectl/secrets/web-token
    configs:
      - source: zenoh-client-web
        target: /etc/placectl/zenoh/client-web.json5
    secrets:
      - source: tls-ca
        target: /etc/placectl/tls/ca.crt
      - source: zenoh-password-web
        target: /etc/placectl/secrets/zenoh-password
      - source: web-token
        target: /etc/placectl/secrets/web-token
    # GET /healthz needs no token and answers 200 only when the gateway answers place-web (as user
    # web) within 2 s; 503 otherwise. The image has Python, no curl.
    healthcheck:
      test:
        - CMD
        - python
        - -c
        - "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8750/healthz', timeout=5)"
      interval: 15s
      timeout: 8s
      retries: 3
      start_period: 30s
    # Stop: open requests and event streams get up to 5 s, then the server closes.
    stop_grace_period: 15s

volumes:
  gateway-db: {}

configs:
  zenoh-router:
    file: ./zenoh/router.json5
  zenoh-client-gateway:
    file: ./zenoh/client-gateway.json5
  zenoh-client-encoder:
    file: ./zenoh/client-encoder.json5
  zenoh-client-learner:
    file: ./zenoh/client-learner.json5
  zenoh-client-worker:
    file: ./zenoh/client-worker.json5
  zenoh-client-web:
    file: ./zenoh/client-web.json5

secrets:
  tls-ca:
    file: ${PLACECTL_SECRETS:-./secrets}/ca.crt
  tls-router-cert:
    file: ${PLACECTL_SECRETS:-./secrets}/router.crt
  tls-router-key:
    file: ${PLACECTL_SECRETS:-./secrets}/router.key
  zenoh-users:
    file: ${PLACECTL_SECRETS:-./secrets}/zenoh-users.txt
  zenoh-password-gateway:
    file: ${PLACECTL_SECRETS:-./secrets}/zenoh-gateway-password
  zenoh-password-encoder:
    file: ${PLACECTL_SECRETS:-./secrets}/zenoh-encoder-password
  zenoh-password-learner:
    file: ${PLACECTL_SECRETS:-./secrets}/zenoh-learner-password
  zenoh-password-worker:
    file: ${PLACECTL_SECRETS:-./secrets}/zenoh-worker-password
  zenoh-password-web:
    file: ${PLACECTL_SECRETS:-./secrets}/zenoh-web-password
  # place-web's bearer token: one word of at least 16 characters (openssl rand -hex 32).
  web-token:
    file: ${PLACECTL_SECRETS:-./secrets}/web-token
