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
batch_size: 32               # windows per sampling batch
workers: 1                   # metric worker processes (2 on an otherwise idle 2-core machine)
guidance: false              # AG reconstruction guidance on linear/dechoi/oracle: false, true (defaults) or a
                             # mapping of dechoi_ros.guidance.GuidanceConfig fields, e.g. {iterations: 3}
out_dir: docs/results
notes:
  - "Data: data_cache/synth_unseen_v1 = 300 sequences of the test subjects 16-17 with object designs never used in training (`dechoi data synth`, style unseen, seed 100; see its synth_report.json). Every generator normalises with its own checkpoint's ranges (from the synth_v1 training windows), so this set needs no statistics of its own."
