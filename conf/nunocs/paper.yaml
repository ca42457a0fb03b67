# The paper's scale: 100k samples, 100 epochs, full PointNet width (64-128-1024 / 512-256-128),
# 1024 points per cloud. For a GPU or a cluster: `nunocs=paper nunocs.device=cuda`.
profile: paper
point_widths: [64, 128, 1024]
head_widths: [512, 256, 128]
scale_widths: [256, 128]
points: 1024
num_samples: 100000
val_fraction: 0.01
epochs: 100
batch_size: 50
lr: 0.01
lr_milestones: [0.5, 0.8]
device: cuda
polarity_epochs: 10
