# For a GPU or a cluster: a wider net and longer training (kPAM's own is a ResNet; this keeps
# the same integral-heatmap design at a size a GPU trains in minutes).
profile: paper
widths: [32, 64, 128, 256, 256]
heatmap_stride: 2
epochs: 80
batch_size: 64
lr: 0.001
device: cuda
num_threads: 2
