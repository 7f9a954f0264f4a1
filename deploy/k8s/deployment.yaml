# primshade replicas: stateless but for the mesh store, which is the shared RWX volume
# of pvc.yaml mounted at /var/lib/primshade in every pod.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: primshade
  labels:
    app.kubernetes.io/name: primshade
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: primshade
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 0   # a new pod must pass /readyz (GL contexts up) before an old one goes
      maxSurge: 1
  template:
    metadata:
      labels:
        app.kubernetes.io/name: primshade
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "8080"
        prometheus.io/path: /metrics
    spec:
      # GPU nodes: the label is set by NVIDIA GPU feature discovery (GPU operator). Remove
      # nodeSelector, tolerations and the nvidia.com/gpu resources to run on CPUs only
      # (Mesa llvmpipe), and then raise the CPU requests instead.
      nodeSelector:
        nvidia.com/gpu.present: "true"
      tolerations:
        - key: nvidia.com/gpu
          operator: Exists
          effect: NoSchedule
      # Where the NVIDIA runtime is not the node's default, uncomment (the GPU operator
      # creates this RuntimeClass):
      # runtimeClassName: nvidia
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: primshade
      # SIGTERM: stop accepting, finish in flight, exit 0. The grace period covers
      # preStop + draining a full queue (docs/DEPLOY.md, "Limits").
      terminationGracePeriodSeconds: 45
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001            # the shared volume is writable by the image's user
        fsGroupChangePolicy: OnRootMismatch
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: primshade
          image: primshade        # rewritten by kustomization.yaml's images:
          args: ["serve"]
          ports:
            - name: http
              containerPort: 8080
              protocol: TCP
          envFrom:
            - configMapRef:
                name: primshade
          env:
            - name: PRIMSHADE_LISTEN
              value: "0.0.0.0:8080"
            - name: PRIMSHADE_DATA_DIR
              value: /var/lib/primshade
            - name: PRIMSHADE_TOKEN
              valueFrom:
                secretKeyRef:
                  name: primshade-token
                  key: token
                  optional: true
            # EGL through libglvnd needs the driver's graphics libraries, not only CUDA's.
            - name: NVIDIA_DRIVER_CAPABILITIES
              value: graphics,compute
            - name: XDG_CACHE_HOME
              value: /tmp/cache
          resources:
            # Placeholders: size from bench/ (docs/DEPLOY.md, "Sizing a replica").
            requests:
              cpu: "2"
              memory: 2Gi
              nvidia.com/gpu: 1
            limits:
              cpu: "4"
              memory: 4Gi
              nvidia.com/gpu: 1
          startupProbe:            # opening GL contexts may take a while on a cold node
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 2
            failureThreshold: 30
          livenessProbe:           # the process serves HTTP at all
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          readinessProbe:          # the GL contexts are up: only then route renders here
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 2
          lifecycle:
            preStop:               # let the endpoint removal reach every proxy before SIGTERM
              exec:
                command: ["sleep", "5"]
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: meshes
              mountPath: /var/lib/primshade
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: meshes
          persistentVolumeClaim:
            claimName: primshade-meshes
        - name: tmp
          emptyDir:
            sizeLimit: 1Gi
