# starref-server settings that are not secret, as FLAGS_<flag> environment variables: the image's
# ENTRYPOINT runs `starref-server --tryfromenv=listen,data_dir,store,sync,eop,tokens,tls_cert,
# tls_key,client_ca,insecure,replica_id,lease_s,default_deadline_s,max_sessions,max_store_mb,
# shutdown_grace_s`, so each variable below is read as the flag of that name (deploy/README.md).
# Flags outside that list can be given as container args in deployment.yaml.
# The PostgreSQL connection string (FLAGS_store) is in the Secret; the replica id comes from the
# pod's name (deployment.yaml).
apiVersion: v1
kind: ConfigMap
metadata:
  name: starref-server
  labels: {app.kubernetes.io/name: starref-server, app.kubernetes.io/part-of: starref}
data:
  # Every interface of the pod: not loopback, so TLS (FLAGS_tls_*) and tokens are required.
  FLAGS_listen: "0.0.0.0:50051"
  # The HTTP/JSON API with /healthz, /readyz and /metrics (HTTPS, the same certificate and tokens).
  FLAGS_http_listen: "0.0.0.0:8080"
  # Local scratch only (the lock file); sessions are in PostgreSQL. An emptyDir.
  FLAGS_data_dir: /data
  # The certificate, key and tokens file from the Secret, mounted at /run/secrets/starref.
  FLAGS_tls_cert: /run/secrets/starref/tls.crt
  FLAGS_tls_key: /run/secrets/starref/tls.key
  FLAGS_tokens: /run/secrets/starref/tokens
  # A session's write lease: a lease that a live stream keeps renewing can be taken over by
  # another replica only once it has gone this long without a write (its replica died, hung or
  # was paused). Takeover after a crash is this plus about 0.2 s.
  FLAGS_lease_s: "5"
  # Server-side deadline of every call but StreamSamples and WatchSession.
  FLAGS_default_deadline_s: "300"
  # About 10 MiB of memory per active session (its epochs, kept for the final estimate): 150
  # sessions fit in the 2 GiB limit with room for gRPC buffers. Raise both together.
  FLAGS_max_sessions: "150"
  # On SIGTERM: open streams end with UNAVAILABLE once their batches are committed (clients
  # resume on another replica), then running calls get this long. terminationGracePeriodSeconds
  # in deployment.yaml is longer (preStop 5 s + this + margin).
  FLAGS_shutdown_grace_s: "20"
