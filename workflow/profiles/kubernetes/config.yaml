# Kubernetes: `pip install -e '.[cluster]'`, then `snakemake --profile workflow/profiles/kubernetes`.
# Uses snakemake-executor-plugin-kubernetes. Kubernetes jobs share no filesystem, so inputs and
# outputs go through a storage provider (S3, snakemake-storage-plugin-s3): set the bucket below,
# and the AWS credentials (or --storage-s3-endpoint-url for another S3 service) in the
# environment. Each pod runs the image below, built from the repo's Dockerfile and pushed:
#   docker build -t your-registry/yodo:latest . && docker push your-registry/yodo:latest
# Pods request the rule's threads, mem_mb and gpu (workflow/rules/). profiles/default/ applies too.
executor: kubernetes
jobs: 50
default-storage-provider: s3
default-storage-prefix: "s3://your-bucket/yodo"
container-image: "your-registry/yodo:latest"
kubernetes-namespace: default
default-resources:
  # Read only where a rule asks for a `gpu` (net training under `profile: paper`).
  gpu_manufacturer: nvidia
  # The pod's ephemeral storage holds its inputs and outputs: a demo video is ~150 MB, paper-scale
  # NUNOCS data a few GB. Snakemake's remote default would ask 50 GB of a job without inputs.
  disk_mb: 10000
# Four minutes-long trial jobs to a pod; set 1 when each job runs many trials.
group-components:
  trials: 4
