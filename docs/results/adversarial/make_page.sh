#!/usr/bin/env bash
# Rebuilds docs/results/adversarial_runs.md/.csv from the files here and the runs' log.jsonl (runs/ is not in git).
set -euo pipefail
cd "$(dirname "$0")/../../.."
python \
  -m \
  dechoi_ros.experiments.adversarial_report \
  --out \
  docs/results/adversarial_runs \
  --row \
  'shipped AG (config/train_ag.yaml)||docs/results/adversarial/adv_first64_shipped.csv|docs/results/adversarial/disc_probe_shipped.json' \
  --row \
  'fine-tuning control (no adversarial term)|runs/ag_finetune|docs/results/adversarial/adv_first64_finetune.csv|docs/results/adversarial/disc_probe_finetune.json' \
  --row \
  'adversarial, fixed lambda_G 0.001|runs/ag_adv_fixed0001|docs/results/adversarial/adv_first64_fixed0001.csv|docs/results/adversarial/disc_probe_fixed0001.json' \
  --row \
  'adversarial, fixed lambda_G 0.005|runs/ag_adv_fixed0005|docs/results/adversarial/adv_first64_fixed0005.csv|docs/results/adversarial/disc_probe_fixed0005.json' \
  --row \
  'adversarial, adaptive lambda_G (0.01..0.05)|runs/ag_adv_adaptive|docs/results/adversarial/adv_first64_adaptive.csv|docs/results/adversarial/disc_probe_adaptive.json' \
  --note \
  'Columns: steps / wall = the run'"'"'s training steps and wall time (log.jsonl; the adversarial runs'"'"' first 300 steps train D alone with the AG frozen, so 1,200 steps = 900 AG updates, as the control'"'"'s 900); lambda_G = its last value; val loss = the EMA weights'"'"' validation loss (diffusion L1 + FK) at the first validation (step 250: the adversarial runs are still the shipped AG then) and at the end. own D acc = the run'"'"'s own disc.pt on 333 held-out test windows (other subjects), real vs that AG'"'"'s sampled windows (`--trained-disc`); fresh D acc = a new probe D (motion inputs, lr 2e-4, 300 steps, 512 training windows) trained alone against that AG'"'"'s samples: how far its samples are from real. Both: window mean score > 0 = real, balanced set. Table columns: Table 1'"'"'s first 64 test windows, DecHOI row, shipped TG, dpm-10, guidance and foot planting on (files in docs/results/adversarial/).' \
  --note \
  '' \
  --note \
  'Commands. Training, from the shipped ag.pt, one torch thread, seed 0: `dechoi train ag --config config/train_ag_adv.yaml --data data_cache/synth_v1 --out runs/ag_adv_fixed0005 --init-weights dechoi_ros/assets/checkpoints/ag.pt --adv-lambda 0.005 --max-minutes 170 --threads 1 --no-progress` (stopped with a STOP file at 1,130 steps), the same without `--adv-lambda` for runs/ag_adv_adaptive (stopped at 916 steps), with `--adv-lambda 0.001 --max-steps 1200` for runs/ag_adv_fixed0001, and `dechoi train ag --config config/train_ag_finetune.yaml --data data_cache/synth_v1 --out runs/ag_finetune --init-weights dechoi_ros/assets/checkpoints/ag.pt --max-steps 900 --threads 1 --no-progress` for the control. The last two ran side by side on the 2-core machine, so their wall times are longer than alone. Scoring, per row (CKPT = a folder with the shipped tg.pt and the run'"'"'s ema.pt as ag.pt): `dechoi eval table1 --data data_cache/synth_v1 --steps 10 --guidance --foot-lock --workers 1 --limit 64 --methods gt,dechoi --checkpoints CKPT --name adv_first64_ROW` (72-94 s each) and `dechoi eval disc-probe --data data_cache/synth_v1 --train-windows 512 --heldout-windows 333 --sources samples --lrs 0.0002 --disc-steps 300 --eval-every 50 --checkpoints CKPT --motion --threads 1 [--trained-disc RUN/disc.pt]` (150-195 s each), run from a snapshot of the repository with outputs under out_adv/ and copied here. Page: `bash docs/results/adversarial/make_page.sh`.' \
  --note \
  '' \
  --note \
  Findings. \
  --note \
  '- D learns: the runs'"'"' own D is above chance on sampled windows at lambda_G 0.005 (0.743) and adaptive (0.812), and at chance at 0.001 (0.500; its training accuracy on the trainer'"'"'s one-step x0 fakes was 1.00, so it learned those fakes, not sampled windows). A fresh probe D tells the shipped AG'"'"'s and the control'"'"'s samples from real at 0.998-1.000 and the adversarial AGs'"'"' at 0.920-0.941: adversarial fine-tuning moves the samples'"'"' end-effector motion toward real (FS 0.069-0.071 and peak joint speed 13.7-16.7 m/s at 0.005 / adaptive, against 0.093 / 24.5 shipped).' \
  --note \
  '- Contact and penetration: lower P_hand comes only with fewer contacts. At 0.005 and adaptive P_hand is 0.078 / 0.073 cm against the control'"'"'s 0.087, but contact F1 falls to 0.581 / 0.529 (control 0.800), C_% to 0.32 / 0.28, R_prec to 0.50 / 0.43, and FID rises 5-7x: the hands stay off the object. At 0.001 P_hand and P_body equal the control'"'"'s within 0.001 cm (0.087; 0.011 / 0.012) while F1 (0.769), C_% (0.442 / 0.458), FS (0.111 / 0.094) and FID (0.182 / 0.110) are worse. No adversarial row is better on contact and penetration without a large loss elsewhere, so the shipped AG stays the non-adversarial one.' \
  --note \
  '- Adaptive against fixed: the adaptive rule (EMA of D'"'"'s margin, x1.02 a step above 1.0, kept in [0.01, 0.05]) reaches its 0.05 cap by step 500, because a D that learns keeps its margin far above 1, and is the worst row. The budgets differ (916 against 1,130 / 1,200 steps). The rule does not fit a D that learns; a gradient-norm ratio (as VQGAN'"'"'s adaptive weight) is the next thing to try.' \
  --note \
  '- The control (plain fine-tuning, 900 steps at lr 1e-4) beats the shipped AG on these 64 windows: F1 0.800 / 0.792, MPJPE 9.22 / 9.49 cm, R_prec 0.770 / 0.734, FID 0.110 / 0.117. On all 333 Table 1 windows (`docs/results/adversarial/table1_finetune.md`, the same table1 command with `--methods gt,dechoi --workers 2` and no `--limit`) the gain is small: F1 0.770 / 0.767 (the shipped figures from docs/results/table1.md as of session 10, scored like the other rows here with the guidance of 5 iterations on every sampler step; that page now has issue 21'"'"'s schedule), MPJPE 9.63 / 9.96 cm, FID 0.085 / 0.089, R_prec 0.753 / 0.752, FS 0.093 / 0.091, P_hand 0.131 / 0.130, pelvis steps and object floor the same. It is not shipped: the gain is within what Tables 2 and 4 would have to confirm.' \
  --note \
  '- At equal budgets (Tables 5 and 7, `dechoi eval ablation table5|table7`: every run 900 AG updates, the adversarial ones after 300 D-only steps, so the 0.005 and adaptive runs above were continued to 1,200 steps in runs/ablation/; the first 64 windows, guidance on, foot planting off): the runs'"'"' own D at 1,200 steps is 0.500 / 0.709 / 0.964 (AUC 0.428 / 0.997 / 0.996) at lambda_G 0.001 / 0.005 / adaptive, and the adaptive row is still the worst (F1 0.541, P_hand 0.094 cm, P_body 0.019 cm, R_prec 0.414, FID 0.751, against 0.798 / 0.087 / 0.013 / 0.739 / 0.110 for plain fine-tuning of the same budget). Its shorter budget above was not the reason ([table 7](table7.md), [table 5](table5.md)).' \
  --note \
  '- The least-bad adversarial row, fixed lambda_G 0.001 (the only one within 0.04 of plain fine-tuning on contact F1 and R_prec), on all 333 Table 1 windows (`docs/results/adversarial/table1_adv_fixed0001.md`, the table1 command above with `--workers 2` and no `--limit`, 729 s): P_hand 0.128 / P_body 0.018 cm against 0.131 / 0.019 (control) and 0.130 / 0.019 (shipped), but contact F1 0.757 (0.770 / 0.767), R_prec 0.685 (0.753 / 0.752), FID 0.141 (0.085 / 0.089), FS 0.114 (0.093 / 0.091) and 19,289 body-under-floor frames (11,677 / 11,248): penetration 0.001-0.003 cm lower for losses elsewhere, so it is not shipped either.'
