# Table 2: unseen object styles (designs never used in training). `dechoi eval table2 --data DIR`
name: table2
title: "Table 2: unseen object styles (first window of each sequence)"
data_dir: ""
split: test
mode: first
limit: 0                     # 0 = every window
methods: [gt, chois, linear, dechoi, oracle]
checkpoints: ""              # folder with tg.pt / ag.pt / chois.pt ("" = dechoi_ros/assets/checkpoints)
tg: ""                       # or explicit files, e.g. runs/tg/ema.pt
ag: ""
chois: ""
evaluator: ""                # "" = dechoi_ros/assets/evaluator/evaluator.pt
body_model: ""               # "" = $DECHOI_SMPLX_MODEL or the shipped mannequin
sampler: dpm
steps: null                  # null = the sampler's default (dpm 20)
seeds: [0]
batch_size: 32
out_dir: docs/results
