# Closer to Dense Object Nets' own budget (a GPU: device=cuda): a wider net, more pairs.
profile: paper
widths: [32, 64, 128, 256]
descriptor_dim: 3
steps: 20000
batch_pairs: 16
matches_per_pair: 1024
nonmatches_per_match: 16
lr: 0.0005
device: cpu
num_threads: 1
