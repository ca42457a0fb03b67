# The default: one thread, <= 30 min per category on these 2-core machines.
profile: cpu
widths: [16, 32, 64, 96]
descriptor_dim: 3
steps: 5000
batch_pairs: 8
lr: 0.001
device: cpu
num_threads: 1
