# CI-sized: proves the chain runs, not that the net is any good.
profile: smoke
widths: [8, 16, 24]
heatmap_stride: 2
epochs: 2
batch_size: 8
lr: 0.002
device: cpu
num_threads: 1
