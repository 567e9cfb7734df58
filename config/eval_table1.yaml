# Table 1: synthetic test subjects, first window of each test sequence. `dechoi eval table1 --data DIR`
name: table1
title: "Table 1: synthetic test subjects 16-17 (first window of each test sequence)"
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
batch_size: 32               # windows per sampling batch
workers: 1                   # metric worker processes (2 on an otherwise idle 2-core machine)
guidance: false              # AG reconstruction guidance on linear/dechoi/oracle: false, true (defaults) or a
                             # mapping of dechoi_ros.guidance.GuidanceConfig fields, e.g. {iterations: 3}
out_dir: docs/results
