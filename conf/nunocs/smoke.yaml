# Seconds: a tiny net on a few hundred samples, for CI and the smoke DAG. Not a usable model.
profile: smoke
point_widths: [16, 32, 64]
head_widths: [32, 32]
scale_widths: [32]
points: 128
num_samples: 200
val_fraction: 0.1
epochs: 2
batch_size: 50
polarity_epochs: 1
polarity_end_points: 32
