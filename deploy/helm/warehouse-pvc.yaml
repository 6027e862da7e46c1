# The volume every pod mounts at /data: drives, the Parquet warehouse, the report and gaze_model.
# ReadWriteMany needs a storage class that offers it (NFS, CephFS, EFS, Filestore, Azure Files).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: gaze-data
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 200Gi
  # storageClassName: nfs-client
