# The default: sized for a 2-core CPU machine shared with other jobs, training <= ~20 min per
# category. Narrower than the paper's net (~0.1 M parameters) and 512 points per cloud: a cell's
# terminal nub, the only sign of which end is up, covers 1-3 % of a view's points, and at 256
# points the battery net turned the axis over on 47 % of the test views (43 % at 512; medians
# 7.5 and 6.1 deg; 1024 points x 5 epochs: 48 %). The polarity stage (polarity.py, 4 epochs,
# ~200 s under load) decides that instead: 17.8 % turned over, median 2.9 deg (unsigned 2.5).
# The gear net at 512 x 10: median 0.6 deg. 512
# points ran at ~76 training samples/s on one idle thread (~50 under load), so 8000 samples x 10
# epochs take ~18 min idle (27-34 min under a load of 5-9).
# One torch thread: on a loaded 2-core machine two threads measured 5x slower (OpenMP
# spin-waits); idle, two threads gave ~1.25x, so nunocs.num_threads=2 is an option.
profile: cpu
point_widths: [32, 64, 256]
head_widths: [128, 64]
scale_widths: [64, 32]
points: 512
num_samples: 8000
val_fraction: 0.02
epochs: 10
batch_size: 50
device: cpu
num_threads: 1
