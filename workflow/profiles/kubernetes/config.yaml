# Kubernetes: `pip install -e '.[cluster]' snakemake-storage-plugin-s3`, then
#   snakemake --profile workflow/profiles/kubernetes
# Uses snakemake-executor-plugin-kubernetes. Kubernetes jobs share no filesystem, so inputs and
# outputs go through a storage provider (S3 here): set the bucket below. The container image must
# have this project installed (`make install` inside it); set it with `container-image`.
executor: kubernetes
jobs: 50
default-storage-provider: s3
default-storage-prefix: "s3://your-bucket/yodo"
container-image: "your-registry/yodo:latest"
kubernetes-namespace: default
printshellcmds: true
rerun-incomplete: true
default-resources:
  mem_mb: 8000
  cpu: 2
