# The shared mesh store: every replica reads and writes the same directory, so a mesh
# uploaded through one pod renders on all of them. Uploads are content-addressed and
# written as temporary file + fsync + rename, so concurrent writers of one mesh are safe.
# ReadWriteMany needs a storage class that provides it (NFS CSI, CephFS, Azure Files,
# AWS EFS, Filestore...): set storageClassName to it. On NFS, mount with
# `lookupcache=positive` (StorageClass mountOptions) so that a mesh uploaded through one pod
# is not hidden from another by a cached "no such file".
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: primshade-meshes
  labels:
    app.kubernetes.io/name: primshade
spec:
  accessModes:
    - ReadWriteMany
  # storageClassName: nfs-csi
  resources:
    requests:
      storage: 20Gi
