# The control of config/train_ag_adv.yaml (issue 22): the same fine-tuning of the shipped action generator with no
# adversarial term, so an adversarial row can be told apart from fine-tuning drift. The adversarial runs spend their
# first 300 steps on D alone (the AG frozen), so this run's 900 steps match their 1,200 in AG updates:
#   setsid nohup dechoi train ag --config config/train_ag_finetune.yaml --data data_cache/synth_v1 --out runs/ag_finetune \
#     --init-weights dechoi_ros/assets/checkpoints/ag.pt --max-steps 900 --threads 1 --no-progress > runs/ag_finetune.log 2>&1 &
kind: ag
data_dir: ""              # dataset folder; pass --data DIR
out_dir: runs/ag_finetune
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
adversarial: false
