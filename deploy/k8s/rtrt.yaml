# The render cluster on Kubernetes: a headless master (Deployment of one,
# on a node labelled rtrt.master=true) behind a Service, and a Deployment of
# workers that reach it by the Service's name. Schema-checked
# (kubernetes-validate); not yet run on a live cluster.
#
#   kubectl label node NODE rtrt.master=true
#   openssl rand -hex 32 >token
#   kubectl create secret generic rtrt-token --from-file=token=token
#   kubectl apply -f deploy/k8s/rtrt.yaml
#   kubectl logs -f deployment/rtrt-master          # the master's stats, once a second
#   kubectl scale deployment/rtrt-worker --replicas=6
#   kubectl delete -f deploy/k8s/rtrt.yaml          # the nodes' /var/cache/rtrt stays
#
# No registry: load the image into each node's container runtime, e.g.
#   docker save rtrt:local | ssh NODE 'sudo ctr -n k8s.io images import -'
# (imagePullPolicy: Never below). The master's port is also published on
# every node as NodePort 30787 for workers and windowed masters' peers
# outside the cluster; drop that Service where nothing outside needs it.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: rtrt-master
  labels: {app: rtrt, role: master}
spec:
  replicas: 1
  # One master at a time: the workers follow whichever answers the Service.
  strategy: {type: Recreate}
  selector:
    matchLabels: {app: rtrt, role: master}
  template:
    metadata:
      labels: {app: rtrt, role: master}
    spec:
      nodeSelector: {rtrt.master: "true"}
      containers:
        - name: master
          image: rtrt:local
          imagePullPolicy: Never
          command: [rtrt-master]
          args:
            - --listen=0.0.0.0:7878
            - --token-file=/run/secrets/rtrt/token
            - --headless
            - --scene=builtin:default
            - --width=512
            - --height=512
            - --stats-json=/out/stats.json
            - --out=/out/last.png
            - --health-file=/tmp/healthy
          ports:
            - {name: workers, containerPort: 7878, protocol: TCP}
          env:
            - {name: RUST_LOG, value: info}
          livenessProbe:
            exec: {command: [rtrt-worker, health, /tmp/healthy, --max-age=5]}
            initialDelaySeconds: 30
            periodSeconds: 5
            failureThreshold: 3
          volumeMounts:
            - {name: token, mountPath: /run/secrets/rtrt, readOnly: true}
            - {name: out, mountPath: /out}
      volumes:
        - name: token
          secret: {secretName: rtrt-token, defaultMode: 0400}
        - name: out
          hostPath: {path: /var/lib/rtrt/out, type: DirectoryOrCreate}
---
apiVersion: v1
kind: Service
metadata:
  name: rtrt-master
  labels: {app: rtrt, role: master}
spec:
  selector: {app: rtrt, role: master}
  ports:
    - {name: workers, port: 7878, targetPort: workers, protocol: TCP}
---
apiVersion: v1
kind: Service
metadata:
  name: rtrt-master-outside
  labels: {app: rtrt, role: master}
spec:
  type: NodePort
  selector: {app: rtrt, role: master}
  ports:
    - {name: workers, port: 7878, targetPort: workers, nodePort: 30787, protocol: TCP}
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: rtrt-worker
  labels: {app: rtrt, role: worker}
spec:
  replicas: 3
  strategy:
    type: RollingUpdate
    rollingUpdate: {maxSurge: 1, maxUnavailable: 0}
  selector:
    matchLabels: {app: rtrt, role: worker}
  template:
    metadata:
      labels: {app: rtrt, role: worker}
    spec:
      containers:
        - name: worker
          image: rtrt:local
          imagePullPolicy: Never
          command: [rtrt-worker]
          args:
            - --master=rtrt-master:7878
            - --token-file=/run/secrets/rtrt/token
            - --cache-dir=/cache
            - --health-file=/tmp/healthy
            - --retry-for=600
          env:
            - {name: RUST_LOG, value: info}
          resources:
            # --threads defaults to the cores the process sees: the node's,
            # whatever the limit; pass --threads to match a CPU limit.
            requests: {cpu: "1"}
          livenessProbe:
            exec: {command: [rtrt-worker, health, /tmp/healthy, --max-age=5]}
            initialDelaySeconds: 60
            periodSeconds: 5
            failureThreshold: 3
          volumeMounts:
            - {name: token, mountPath: /run/secrets/rtrt, readOnly: true}
            - {name: cache, mountPath: /cache}
      volumes:
        - name: token
          secret: {secretName: rtrt-token, defaultMode: 0400}
        # Per node and kept across pod restarts: a rescheduled worker on a
        # node that had the scene uploads nothing.
        - name: cache
          hostPath: {path: /var/cache/rtrt, type: DirectoryOrCreate}
