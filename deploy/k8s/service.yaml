apiVersion: v1
kind: Service
metadata:
  name: primshade
  labels:
    app.kubernetes.io/name: primshade
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: primshade
  ports:
    - name: http
      port: 8080
      targetPort: http   # the container port named http (8080) in deployment.yaml
      protocol: TCP
