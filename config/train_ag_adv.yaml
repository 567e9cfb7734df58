# Contact-aware adversarial fine-tuning of the shipped action generator (issue 22), with a discriminator warm-up.
# D's first 300 steps train D alone on the frozen AG's x0 estimates (adv_warmup_steps; the AG is not updated and gets
# no L_G); from then on every step is the usual AG step + lambda_G * L_G, then one D step.
# docs/results/disc_probe_motion.md: with motion inputs and lr 2e-4 a D trained alone on the shipped AG's samples reaches >= 0.9 held-out accuracy
# from ~175 steps. The log's train_d_acc is D's accuracy on each step's windows (before its update).
# max_steps counts the warm-up steps too. Checkpoints every 4 minutes; rerun the same command with --resume to
# continue (the warm-up count, D, its optimiser and lambda_G are in last.pt). Touch OUT/STOP to end a run cleanly.
#
# adaptive lambda_G (adv_lambda 0: starts at 0.01, kept in [0.01, 0.05] by D's margin):
#   setsid nohup dechoi train ag --config config/train_ag_adv.yaml --data data_cache/synth_v1 --out runs/ag_adv_adaptive \
#     --init-weights dechoi_ros/assets/checkpoints/ag.pt --max-minutes 170 --threads 1 --no-progress > runs/ag_adv_adaptive.log 2>&1 &
# fixed lambda_G (here 0.03, the middle of table7's fixed values):
#   setsid nohup dechoi train ag --config config/train_ag_adv.yaml --data data_cache/synth_v1 --out runs/ag_adv_fixed003 \
#     --init-weights dechoi_ros/assets/checkpoints/ag.pt --adv-lambda 0.03 --max-minutes 170 --threads 1 --no-progress > runs/ag_adv_fixed003.log 2>&1 &
# continue either: the same line with --resume (keep --adv-lambda for the fixed run; --init-weights is ignored
# once OUT/last.pt exists).
kind: ag
data_dir: ""              # dataset folder; pass --data DIR
out_dir: runs/ag_adv
# denoiser: the shipped AG's sizes (config/train_ag.yaml), so --init-weights loads every tensor
width: 128
layers: 4
heads: 4
ff_mult: 2
dropout: 0.1
text_mode: cross
text_encoder: minilm
lr: 1.0e-4                # fine-tuning (dechoi eval ablation table5 / table7 start from this config); the paper's lr
warmup_steps: 100         # the AG's lr warm-up, counted from its first update (after D's warm-up)
batch_size: 32
grad_clip: 1.0
ema_decay: 0.999
loss_weights: {l1: 1.0, fk: 1.0}
max_steps: 200000         # warm-up included; bound a run with --max-minutes / --max-steps
max_minutes: 0
ckpt_every_minutes: 4
val_every: 250
val_batches: 4
log_every: 25
seed: 0
num_threads: 1
# adversarial
adversarial: true
adv_lambda: 0.0           # 0: adaptive lambda_G; --adv-lambda X (0 < X <= 1) fixes it
adv_disc_lr: 2.0e-4       # 2e-5 (the default) leaves D at chance for hundreds of steps (docs/results/disc_probe.md)
adv_points: 64
adv_motion: true          # end-effector velocity/acceleration inputs: the cue that separates the AG's samples
adv_warmup_steps: 300
