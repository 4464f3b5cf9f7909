# starref scale-out with podman-compose 1.0 (or docker compose): PostgreSQL, two starref-server
# replicas sharing their sessions through it, and nginx in front (gRPC over TLS, published on
# 127.0.0.1:8443; the HTTP/JSON API over HTTPS on 127.0.0.1:8444).
#
#   make container                       # starref-server:$STARREF_VERSION (and the base image)
#   deploy/README.md, "Compose": make deploy/secrets/ (certificate, key, CA, tokens, passwords)
#   podman-compose -f deploy/compose.yaml up -d    # builds starref-postgres and starref-nginx
#   starref health --server localhost:8443 --ca deploy/secrets/ca.crt
#   podman-compose -f deploy/compose.yaml down
#
# Every image is built locally FROM debian:bookworm-slim (scripts/container-base): there is no
# image registry here. The services find each other by name on the project's network: with
# podman 4.3 and CNI that needs the dnsname plugin (Debian package
# golang-github-containernetworking-plugin-dnsname). podman-compose 1.0.3 cannot run services with
# `network_mode: host` (it always adds its own network too, which podman refuses).
#
# Paths are relative to this file's directory. STARREF_SECRETS [./secrets] is where the secret
# files are; STARREF_VERSION [0.1.0] the tag of the starref-server image; STARREF_PORT [8443]
# the port nginx is published on (on 127.0.0.1).

x-starref: &starref
  image: starref-server:${STARREF_VERSION:-0.1.0}
  restart: on-failure
  depends_on: [postgres]
  # starref-server drains on SIGTERM (open streams end with UNAVAILABLE once what they sent is
  # committed; clients resume on the other replica through nginx), within --shutdown-grace-s.
  stop_signal: SIGTERM
  stop_grace_period: 15s
  secrets: [tls_crt, tls_key, ca_crt, tokens, pgpass]
  # No `ulimits:` here: on this kind of host a container given only some limits gets podman's
  # defaults for the others, which fail with EPERM (nproc); scripts/container-setup sets
  # nofile=20000 and nproc=32768 for every container in containers.conf.

services:
  postgres:
    build: {context: ., dockerfile: postgres.Dockerfile}
    image: starref-postgres:15
    restart: on-failure
    environment:
      POSTGRES_PASSWORD_FILE: /run/secrets/pg_password
      # Password (scram-sha-256) connections from any address: the port is not published, only
      # the project's network reaches it.
      PG_ALLOW: 0.0.0.0/0 ::/0
    secrets: [pg_password]
    volumes: [pgdata:/var/lib/postgresql/data]
    stop_signal: SIGINT

  starref-a:
    <<: *starref
    environment: &starref-env
      # The image's ENTRYPOINT reads these FLAGS_* variables (--tryfromenv); see docs/operations.md.
      # FLAGS_listen is the image's default, 0.0.0.0:50051: not loopback, so TLS and tokens.
      FLAGS_replica_id: a
      FLAGS_store: postgres://starref@postgres:5432/starref
      FLAGS_lease_s: "5"
      FLAGS_tls_cert: /run/secrets/tls_crt
      FLAGS_tls_key: /run/secrets/tls_key
      FLAGS_tokens: /run/secrets/tokens
      FLAGS_shutdown_grace_s: "5"
      # The HTTP/JSON API and /metrics, HTTPS with the same certificate and tokens; nginx
      # publishes it on 127.0.0.1:${STARREF_HTTP_PORT:-8444}.
      FLAGS_http_listen: 0.0.0.0:8080
      # libpq reads the database password from this file (host:port:db:user:password).
      PGPASSFILE: /run/secrets/pgpass
      # The image's health check: TLS to this replica (the certificate names localhost).
      STARREF_HEALTH_SERVER: localhost:50051
      STARREF_HEALTH_FLAGS: --ca /run/secrets/ca_crt
    volumes: [a-data:/data]

  starref-b:
    <<: *starref
    environment:
      <<: *starref-env
      FLAGS_replica_id: b
    volumes: [b-data:/data]

  nginx:
    build: {context: ., dockerfile: nginx.Dockerfile}
    image: starref-nginx:1.22
    restart: on-failure
    depends_on: [starref-a, starref-b]
    ports: ["127.0.0.1:${STARREF_PORT:-8443}:8443", "127.0.0.1:${STARREF_HTTP_PORT:-8444}:8444"]
    volumes: [./nginx.conf:/etc/nginx/nginx.conf:ro]
    secrets:
      - {source: tls_crt, target: /run/secrets/tls.crt}
      - {source: tls_key, target: /run/secrets/tls.key}
      - {source: ca_crt, target: /run/secrets/ca.crt}
    stop_signal: SIGQUIT

secrets:
  # The server's certificate and key (PEM; SANs: localhost, 127.0.0.1 and starref, the name nginx
  # verifies), the CA that signed it, the tokens file (PRINCIPAL ROLE SHA256HEX), the database
  # password, and the same password as a libpq password file. The replicas run as uid 10001:
  # tls.key and pgpass must be readable by it (chgrp 10001, chmod 0640); see docs/operations.md.
  tls_crt: {file: "${STARREF_SECRETS:-./secrets}/tls.crt"}
  tls_key: {file: "${STARREF_SECRETS:-./secrets}/tls.key"}
  ca_crt: {file: "${STARREF_SECRETS:-./secrets}/ca.crt"}
  tokens: {file: "${STARREF_SECRETS:-./secrets}/tokens"}
  pg_password: {file: "${STARREF_SECRETS:-./secrets}/pg_password"}
  pgpass: {file: "${STARREF_SECRETS:-./secrets}/pgpass"}

volumes:
  pgdata:
  # /data of each replica: the lock file and anything local; sessions live in PostgreSQL.
  a-data:
  b-data:
