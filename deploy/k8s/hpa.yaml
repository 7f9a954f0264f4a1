# Scale on CPU (needs only metrics-server). Software rendering is CPU-bound, so CPU tracks
# load there; on GPUs the CPU does the PNG encoding and the request handling, so prefer
# queue-depth/hpa.yaml (replace this file with it: two HPAs must not target one Deployment).
# maxReplicas: no more than the GPUs the cluster can give (one per pod).
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: primshade
  labels:
    app.kubernetes.io/name: primshade
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: primshade
  minReplicas: 2
  maxReplicas: 8
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    scaleDown:
      stabilizationWindowSeconds: 300   # new pods must open GL contexts: don't flap
