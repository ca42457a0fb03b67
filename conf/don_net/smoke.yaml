# CI: a few steps, only to prove the stage end to end.
profile: smoke
widths: [8, 16, 24]
descriptor_dim: 3
steps: 20
batch_pairs: 2
matches_per_pair: 64
log_every: 5
lr: 0.002
device: cpu
num_threads: 1
