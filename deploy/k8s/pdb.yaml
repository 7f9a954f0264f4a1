# Keep one replica serving through node drains and upgrades.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: primshade
  labels:
    app.kubernetes.io/name: primshade
spec:
  minAvailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: primshade
