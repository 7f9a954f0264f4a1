# ingress-nginx controller settings that ingress.yaml needs: a cache zone, and permission
# for the snippet annotation that turns the cache on for /v1/render. Merge these keys into
# your controller's ConfigMap (name and namespace below are the Helm chart's defaults; with
# Helm, set them under controller.config instead). Apply this BEFORE ingress.yaml: the
# controller rejects a snippet that names an unknown cache zone.
apiVersion: v1
kind: ConfigMap
metadata:
  name: ingress-nginx-controller
  namespace: ingress-nginx
data:
  allow-snippet-annotations: "true"
  annotations-risk-level: Critical     # configuration-snippet is rated Critical (>= 1.12)
  # 16 MiB of keys is about 128k cached URLs; max_size bounds the images on disk.
  http-snippet: |
    proxy_cache_path /tmp/nginx-cache/primshade levels=1:2 keys_zone=primshade_render:16m max_size=2g inactive=1h use_temp_path=off;
