# ClusterIP Service of the replicas. gRPC keeps one long-lived HTTP/2 connection per client and
# multiplexes every call on it, and a Service (kube-proxy) balances connections, not calls: all of
# one ground station's flights would land on whichever pod its connection reached. Put an L7
# proxy that balances each call in front: ingress.yaml (ingress-nginx, which sends each call to a
# pod of this Service's endpoints directly), or nginx as in deploy/nginx.conf. In-cluster clients
# can balance themselves instead, through a headless Service (clusterIP: None) and gRPC's
# round_robin policy over the DNS name.
apiVersion: v1
kind: Service
metadata:
  name: starref-server
  labels: {app.kubernetes.io/name: starref-server, app.kubernetes.io/part-of: starref}
spec:
  type: ClusterIP
  selector: {app.kubernetes.io/name: starref-server}
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      protocol: TCP
      appProtocol: grpc
    - name: http
      port: 8080
      targetPort: http
      protocol: TCP
      appProtocol: https
