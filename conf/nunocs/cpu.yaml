# The default: sized for a 2-core CPU machine shared with other jobs, training <= ~20 min per
# category. Narrower than the paper's net (~0.1 M parameters) and 256 points per cloud; measured
# 120-230 training samples/s on one thread while other jobs ran, so 8000 samples x 16 epochs
# ~ 10-18 min (a 20-epoch run on 8000 datagen gear samples took
# ~21 min under heavy load). One torch thread: on a loaded 2-core machine two threads measured 5x
# slower (OpenMP spin-waits); idle, two threads gave ~1.25x, so nunocs.num_threads=2 is an option.
profile: cpu
point_widths: [32, 64, 256]
head_widths: [128, 64]
scale_widths: [64, 32]
points: 256
num_samples: 8000
val_fraction: 0.02
epochs: 16
batch_size: 50
device: cpu
num_threads: 1
