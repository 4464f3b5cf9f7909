# Two starref-server replicas sharing their sessions through PostgreSQL (FLAGS_store from the
# Secret). Any replica serves any session; one writes a given session at a time through a lease
# held in PostgreSQL, so the pods need no identity, no volume and no stickiness.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: starref-server
  labels: {app.kubernetes.io/name: starref-server, app.kubernetes.io/part-of: starref}
spec:
  replicas: 2
  selector:
    matchLabels: {app.kubernetes.io/name: starref-server}
  strategy:
    type: RollingUpdate
    # Never fewer than 2 serving during a rollout: the new pod is ready before an old one drains.
    rollingUpdate: {maxSurge: 1, maxUnavailable: 0}
  template:
    metadata:
      labels: {app.kubernetes.io/name: starref-server, app.kubernetes.io/part-of: starref}
      # Prometheus' kubernetes_sd convention: scrape /metrics on the HTTP port (HTTPS, no token).
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/scheme: https
        prometheus.io/port: "8080"
        prometheus.io/path: /metrics
    spec:
      # Longer than preStop (5 s) + FLAGS_shutdown_grace_s (20 s) + the final commit, so the
      # kubelet's SIGKILL never cuts a drain short.
      terminationGracePeriodSeconds: 45
      # Matches the image's user (uid/gid 10001); fsGroup makes the Secret's files and the
      # emptyDirs readable and writable by it.
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile: {type: RuntimeDefault}
      # Prefer the two replicas on different nodes: losing a node then loses one replica.
      affinity:
        podAntiAffinity:
          preferredDuringSchedulingIgnoredDuringExecution:
            - weight: 100
              podAffinityTerm:
                topologyKey: kubernetes.io/hostname
                labelSelector:
                  matchLabels: {app.kubernetes.io/name: starref-server}
      containers:
        - name: starref-server
          image: starref-server:0.1.0   # push to your registry and put its name here
          imagePullPolicy: IfNotPresent
          ports:
            - {name: grpc, containerPort: 50051, protocol: TCP}
            - {name: http, containerPort: 8080, protocol: TCP}
          envFrom:
            - configMapRef: {name: starref-server}
          env:
            # Each pod's own name as its replica id (in leases and logs).
            - name: FLAGS_replica_id
              valueFrom: {fieldRef: {fieldPath: metadata.name}}
            # The PostgreSQL connection string and the password libpq reads: from the Secret.
            - name: FLAGS_store
              valueFrom: {secretKeyRef: {name: starref-server, key: store}}
            - name: PGPASSWORD
              valueFrom: {secretKeyRef: {name: starref-server, key: pgpassword}}
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: [ALL]}
          volumeMounts:
            - {name: data, mountPath: /data}
            - {name: tmp, mountPath: /tmp}
            - {name: secrets, mountPath: /run/secrets/starref, readOnly: true}
          # Requests: what one replica needs at a steady few flights (ingest is a few % of a core
          # per flight at real time). Limits: bursts of replay on takeover or at start-up use up
          # to 2 cores (--recovery-threads); memory is about 10 MiB per active session (its
          # epochs, kept for the final estimate): 2 GiB covers FLAGS_max_sessions = 150 with
          # room for gRPC buffers (64 MiB messages).
          resources:
            requests: {cpu: 500m, memory: 512Mi}
            limits: {cpu: "2", memory: 2Gi}
          # The probes run the client's own health command over TLS, as a client would
          # (grpc.health.v1; it needs no token). Kubernetes' native probe, `grpc: {port: 50051}`
          # (1.24+), speaks plaintext only: use it instead if the pods listen without TLS
          # (--insecure, with TLS ended at the ingress and a trusted pod network):
          #   readinessProbe: {grpc: {port: 50051}, periodSeconds: 5}
          #   livenessProbe:  {grpc: {port: 50051}, periodSeconds: 10, failureThreshold: 3}
          # Start-up: with PostgreSQL nothing is replayed at start (sessions load when asked for);
          # the startup probe still allows 5 minutes, for SQLite-backed use of the same manifest.
          startupProbe:
            exec:
              command: [starref, health, --server, "localhost:50051", --ca, /run/secrets/starref/ca.crt,
                        --call-deadline-s, "3"]
            periodSeconds: 5
            timeoutSeconds: 5
            failureThreshold: 60
          # Readiness and liveness over the HTTP port (FLAGS_http_listen): /readyz also fails when
          # PostgreSQL does not answer or the server drains; /healthz only once it drains. The
          # kubelet does not verify the certificate of an HTTPS probe.
          readinessProbe:
            httpGet: {path: /readyz, port: http, scheme: HTTPS}
            periodSeconds: 5
            timeoutSeconds: 5
            failureThreshold: 2
          livenessProbe:
            httpGet: {path: /healthz, port: http, scheme: HTTPS}
            periodSeconds: 10
            timeoutSeconds: 5
            failureThreshold: 3
          lifecycle:
            # The pod is taken out of the Service's endpoints while SIGTERM is sent; this pause
            # lets the ingress stop routing new calls here before the server drains, so no call
            # arrives at a server that is shutting down.
            preStop:
              exec: {command: [sleep, "5"]}
      volumes:
        # Scratch: the server's lock file and local files; sessions are in PostgreSQL.
        - name: data
          emptyDir: {sizeLimit: 1Gi}
        - name: tmp
          emptyDir: {sizeLimit: 256Mi}
        - name: secrets
          secret:
            secretName: starref-server
            defaultMode: 0440
            items:
              - {key: tls.crt, path: tls.crt}
              - {key: tls.key, path: tls.key}
              - {key: ca.crt, path: ca.crt}
              - {key: tokens, path: tokens}
