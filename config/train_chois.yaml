# CHOIS-style baseline: one network, all 216 features from the start frame + goal only (no paths), text as a token.
# `dechoi train chois --config config/train_chois.yaml --data DIR`; same width, losses and optimiser as the AG.
kind: chois
data_dir: ""              # dataset folder; pass --data DIR
out_dir: runs/chois
# denoiser: 4 layers, 4 heads (paper); width 128 measured ~0.9 s/step (batch 32) on one shared CPU core
width: 128
layers: 4
heads: 4
ff_mult: 2
dropout: 0.1
text_mode: token           # CHOIS-style: the pooled text embedding as an extra sequence token
text_encoder: minilm      # minilm (offline default) or clip
lr: 3.0e-4                 # paper: 1e-4; raised (with warm-up) for the ~1-2k-step CPU budget of the shipped run
warmup_steps: 200
batch_size: 32
grad_clip: 1.0
ema_decay: 0.999
loss_weights: {l1: 1.0, fk: 1.0}
max_steps: 200000
max_minutes: 0            # 0 = no time limit
ckpt_every_minutes: 4
val_every: 250
val_batches: 4
log_every: 25
seed: 0
num_threads: 1
