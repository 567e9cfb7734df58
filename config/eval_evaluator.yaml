# Motion-text evaluator (R_prec / FID / DIV). `dechoi eval train-evaluator --data DIR`
data_dir: ""                 # dataset folder; pass --data DIR
out: ""                      # "" = the shipped dechoi_ros/assets/evaluator/evaluator.pt
model:
  embed_dim: 32              # small: FID covariances are estimated from a few hundred test windows
  hidden: 128
  text_dim: 384              # MiniLM
  dropout: 0.1
  init_temperature: 0.07
lr: 1.0e-3
weight_decay: 1.0e-4
batch_size: 128
max_steps: 800
max_minutes: 24              # the CPU is shared: stop after this much wall time
val_every: 100
val_subjects: [15]           # held-out training subject for picking the best step (test subjects never seen)
noise_std: 0.005             # metres of joint jitter
seed: 0
num_threads: 1
