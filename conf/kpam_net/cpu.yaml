# The default: sized for a 2-core CPU machine shared with other jobs, <= ~20 min per category and
# variant on one thread (~0.28 M parameters, 64 px crops, heatmaps at 32 x 32).
profile: cpu
widths: [16, 32, 64, 96]
heatmap_stride: 2
epochs: 30
batch_size: 32
lr: 0.002
device: cpu
num_threads: 1
