"""``dechoi eval ablation``: rows that share a recipe train once, finished runs are reused, unfinished ones
continue (max_steps only bounds a run: below the recipe's it resumes, above it is refused), --rows selects, the
tables are written with their rows and columns (table5 / table7 with the adversarial rows' own-D accuracy), bad
input is one line (exit 2). Tiny networks, tiny data and 2-4 step budgets (1 D-only warm-up step)."""
import dataclasses
import json
import math

import pytest
import torch

from dechoi_ros.errors import DechoiError
from dechoi_ros.experiments.ablation import (ABLATION_COLUMNS, FIXED_LAMBDAS, AblationOptions, recipe_config,
                                            run_ablation, select_rows, table_rows, training_summary,
                                            unique_recipes)
from dechoi_ros.training.trainer import Trainer
from gen_fixtures import metric_windows, random_text_bank, window_tensors

#: D updates of table5's full row in the tests: 1 D-only warm-up step + 2 AG steps, one D step each.
ADV_UPDATES = 3
TINY = dict(width=16, layers=1, heads=2, dropout=0.0, val_batches=1, val_every=0, log_every=1,
            ckpt_every_minutes=0)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """Training data, a text bank, tiny 'shipped' TG and AG weights, test windows and an evaluator."""
    from pathlib import Path

    from dechoi_ros.evaluation.testset import TestWindows
    from dechoi_ros.models.evaluator import EvaluatorConfig, MotionTextEvaluator
    from dechoi_ros.models.generators import make_generator
    from dechoi_ros.models.checkpoint import atomic_save, weights_payload
    from dechoi_ros.training.data import TrainingData

    train, lo, hi = window_tensors(8, frames=120, seed=0)
    val, _, _ = window_tensors(4, frames=120, seed=1)
    data = TrainingData(train, val, lo, hi, {"train_windows": 8})
    folder = tmp_path_factory.mktemp("shipped")
    torch.manual_seed(0)
    shipped = {}
    for kind in ("tg", "ag"):
        gen = make_generator(kind, width=16, layers=1, heads=2, text_dim=384, dropout=0.0)
        gen.set_normalization(lo, hi)
        shipped[kind] = str(folder / f"{kind}.pt")
        atomic_save(weights_payload(kind, gen.config_dict(), gen.state_dict(),
                                    {"train_config": {"text_encoder": "minilm"}, "step": 0}), shipped[kind])
    windows = TestWindows.load_fixture(Path(__file__).parent / "data" / "eval_test_windows.npz")
    # the own-D held-out set needs skeleton offsets (the fixture has none)
    disc_windows = dataclasses.replace(windows, rest_offsets=metric_windows(len(windows))[1].numpy())
    evaluator = MotionTextEvaluator(EvaluatorConfig(embed_dim=8, hidden=16)).eval()
    return dict(data=data, bank=random_text_bank(dim=384), shipped=shipped, windows=windows, evaluator=evaluator,
                disc_windows=disc_windows)


def _opts(tmp_path, inputs, table, **kw):
    base = dict(table=table, runs_dir=str(tmp_path / "runs"), out_dir=str(tmp_path / "results"), steps=2,
                batch_size=4, windows=4, workers=1, init_ag=inputs["shipped"]["ag"], tg=inputs["shipped"]["tg"],
                d_warmup=1,
                train_overrides=dict(TINY), progress=False, command="dechoi eval ablation " + table)
    base.update(kw)
    return AblationOptions(**base)


def _run(opts, inputs):
    return run_ablation(opts, data=inputs["data"], bank=inputs["bank"], windows=inputs["windows"],
                        evaluator=inputs["evaluator"], disc_windows=inputs["disc_windows"])


@pytest.fixture
def trains(monkeypatch):
    """The run folders Trainer.train was called for, in order."""
    calls = []
    real = Trainer.train

    def spy(self, *args, **kw):
        calls.append(self.out_dir.name)
        return real(self, *args, **kw)

    monkeypatch.setattr(Trainer, "train", spy)
    return calls


def test_rows_that_share_a_recipe_train_once_and_finished_runs_are_reused(tmp_path, inputs, trains):
    opts = _opts(tmp_path, inputs, "decoupled", steps=4, evaluate=False)
    res = _run(opts, inputs)
    assert trains == ["scratch_chois", "scratch_tg", "scratch_ag"]  # 4 rows, 3 recipes
    assert res.trained == trains and not res.reused and not res.paths
    steps = {n: torch.load(tmp_path / "runs" / n / "ema.pt", weights_only=True)["meta"]["step"] for n in trains}
    assert steps == {"scratch_chois": 4, "scratch_tg": 2, "scratch_ag": 2}  # N vs N/2 + N/2
    stamp = {n: (tmp_path / "runs" / n / "ema.pt").stat().st_mtime_ns for n in trains}
    trains.clear()
    again = _run(opts, inputs)
    assert trains == [] and again.reused == ["scratch_chois", "scratch_tg", "scratch_ag"]
    assert stamp == {n: (tmp_path / "runs" / n / "ema.pt").stat().st_mtime_ns for n in stamp}
    # a run stored before the adv_motion / adv_warmup_steps options existed was trained with their defaults
    old = tmp_path / "runs" / "scratch_tg" / "ema.pt"
    payload = torch.load(old, weights_only=True)
    for key in ("adv_motion", "adv_warmup_steps"):
        payload["meta"]["train_config"].pop(key)
    torch.save(payload, old)
    assert _run(opts, inputs).reused == ["scratch_chois", "scratch_tg", "scratch_ag"] and trains == []
    # table7's adaptive row is table5's full row: trained by one table, reused by the other
    _run(_opts(tmp_path, inputs, "table5", rows=["full"], evaluate=False), inputs)
    assert trains == ["full"]
    t7 = _run(_opts(tmp_path, inputs, "table7", rows=["adaptive"], evaluate=False), inputs)
    assert trains == ["full"] and t7.reused == ["full"]
    # a run of other options in the folder is refused in one line, before anything trains
    with pytest.raises(DechoiError, match="holds a run of other options.*lr 0.0001 .wanted 0.0005") as err:
        _run(_opts(tmp_path, inputs, "table7", rows=["adaptive"], lr=5e-4, evaluate=False), inputs)
    assert "\n" not in str(err.value) and trains == ["full"]
    # the adversarial rule's final state, as the notes report it
    summary = training_summary(unique_recipes(select_rows(_opts(tmp_path, inputs, "table5"))[1])[-1],
                               _opts(tmp_path, inputs, "table5"))
    adv = summary["adversarial"]
    assert 0.01 <= adv["lam"] <= 0.05 and adv["updates"] == ADV_UPDATES and math.isfinite(adv["ema_margin"])
    assert math.isfinite(adv["d_real"]) and math.isfinite(adv["d_fake"]) and adv["log_step"] == 3
    assert 0.0 <= adv["train_d_acc"] <= 1.0
    assert summary["init"]["from"].endswith("ag.pt") and summary["init"]["loaded"] > 0


def test_table5_and_table7_recipes_start_from_their_configs():
    """Non-adversarial rows: config/train_ag_finetune.yaml for --steps; adversarial rows: config/train_ag_adv.yaml
    for its D-only warm-up plus the same --steps of AG updates; table7: fixed 0.001 / 0.005 and the adaptive row."""
    t5 = AblationOptions(table="table5", data_dir="d")
    recs = {r.name: r for r in unique_recipes(table_rows(t5))}
    assert list(recs) == ["token", "token_adv", "cross", "full"]
    for name, rec in recs.items():
        cfg = recipe_config(rec, t5)
        assert cfg.lr == 1e-4 and cfg.warmup_steps == 100 and cfg.batch_size == 32
        assert rec.init_weights.endswith("ag.pt")
        if rec.adversarial:
            assert rec.config == "train_ag_adv" and cfg.max_steps == 1200 and cfg.adv_warmup_steps == 300
            assert cfg.adv_disc_lr == 2e-4 and cfg.adv_motion and cfg.adv_lambda == 0.0
        else:
            assert rec.config == "train_ag_finetune" and cfg.max_steps == 900 and not cfg.adversarial
        assert cfg.text_mode == ("token" if name.startswith("token") else "cross")
    assert "1200 steps (300 D-only + 900 AG updates)" in recs["full"].describe()
    t7 = unique_recipes(table_rows(AblationOptions(table="table7", steps=50)))
    assert FIXED_LAMBDAS == (0.001, 0.005)
    assert [(r.name, r.adv_lambda, r.steps) for r in t7] == [("lambda_0.001", 0.001, 350), ("lambda_0.005", 0.005, 350),
                                                             ("full", 0.0, 350)]
    # decoupled keeps the 10 % warm-up of its from-scratch runs
    scratch = unique_recipes(table_rows(AblationOptions(table="decoupled", steps=1200)))
    assert [recipe_config(r, AblationOptions()).warmup_steps for r in scratch] == [120, 60, 60]


def test_max_steps_only_bounds_a_run(tmp_path, inputs, trains):
    """A run below the recipe's steps resumes to them, one at them is finished, one past them is refused."""
    _run(_opts(tmp_path, inputs, "table5", rows=["cross"], evaluate=False), inputs)
    ema = tmp_path / "runs" / "cross" / "ema.pt"
    assert torch.load(ema, weights_only=True)["meta"]["train_config"]["max_steps"] == 2
    more = _run(_opts(tmp_path, inputs, "table5", rows=["cross"], steps=3, evaluate=False), inputs)
    assert more.trained == ["cross"] and trains == ["cross", "cross"]
    assert torch.load(ema, weights_only=True)["meta"]["step"] == 3
    same = _run(_opts(tmp_path, inputs, "table5", rows=["cross"], steps=3, evaluate=False), inputs)
    assert same.reused == ["cross"] and trains == ["cross", "cross"]
    with pytest.raises(DechoiError, match="holds a run at step 3, past this recipe's 2 steps") as err:
        _run(_opts(tmp_path, inputs, "table5", rows=["cross"], steps=2, evaluate=False), inputs)
    assert "\n" not in str(err.value) and trains == ["cross", "cross"]
    # a run trained elsewhere with the same options and copied in says so in the notes
    payload = torch.load(ema, weights_only=True)
    payload["meta"]["train_config"]["out_dir"] = str(tmp_path / "elsewhere" / "ag_finetune")
    torch.save(payload, ema)
    opts = _opts(tmp_path, inputs, "table5", rows=["cross"], steps=3)
    rec = next(r for r in unique_recipes(table_rows(opts)) if r.name == "cross")
    assert training_summary(rec, opts)["trained_in"].endswith("elsewhere/ag_finetune")


def test_adversarial_rows_show_their_own_d_accuracy(tmp_path, inputs, trains):
    res = _run(_opts(tmp_path, inputs, "table5", windows=2, rows=["cross", "full"]), inputs)
    assert res.scored == ["cross", "full"] and res.disc_scored == ["full"] and not res.disc_cached
    md = (tmp_path / "results" / "table5.md").read_text()
    lines = md.splitlines()
    header = next(line for line in lines if line.startswith("| Method |"))
    assert header.endswith("| D acc | D AUC |")
    by_label = {line.split(" | ")[0][2:]: line for line in lines if line.startswith("| ")}
    assert by_label["GT (reference)"].endswith("| - | - |")
    assert by_label["Cross-attention, no adversarial"].endswith("| - | - |")
    assert by_label["Token text, no adversarial"].endswith("| - | - |")  # not trained
    full = by_label["DecHOI: cross-attention + adversarial (adaptive lambda_G)"].strip("|").split("|")
    acc, auc = float(full[-2]), float(full[-1])
    assert 0.0 <= acc <= 1.0 and 0.0 <= auc <= 1.0
    assert "D acc / D AUC: each adversarial row's own discriminator" in md and "Per row: full " in md
    assert "Not scored yet: token_adv." in md and "900 AG updates" not in md  # the tests' budget is 2
    assert "1 D-only steps first" in md and "train_d_acc" in md
    import csv as csv_module

    csv = list(csv_module.reader((tmp_path / "results" / "table5.csv").read_text().splitlines()))
    assert csv[0][-2:] == ["D_acc", "D_AUC"] and all(len(r) == len(csv[0]) for r in csv)
    assert [r[-2] != "" for r in csv[1:]] == [False, False, False, False, True] and float(csv[-1][-2]) == acc
    run = json.loads((tmp_path / "results" / "table5_run.json").read_text())["rows"]
    assert run["full"]["own_disc"]["acc"] == acc and run["full"]["own_disc"]["windows"] == 4
    assert run["cross"]["own_disc"] is None
    # kept: a re-run scores nothing again
    again = _run(_opts(tmp_path, inputs, "table5", windows=2, rows=["cross", "full"], train=False), inputs)
    assert again.disc_cached == ["full"] and not again.disc_scored and not again.scored


def test_an_unfinished_run_continues_and_rows_selects(tmp_path, inputs, trains):
    run = tmp_path / "runs" / "token"
    run.mkdir(parents=True)
    (run / "STOP").touch()  # the run stops before its first step, as after a STOP file or SIGTERM
    opts = _opts(tmp_path, inputs, "table5", rows=["token"], evaluate=False)
    first = _run(opts, inputs)
    assert first.stopped == ["token"]
    assert torch.load(run / "last.pt", weights_only=True)["step"] == 0
    (run / "STOP").unlink()
    second = _run(opts, inputs)
    assert second.trained == ["token"] and not second.stopped and trains == ["token", "token"]
    last = torch.load(run / "last.pt", weights_only=True)
    assert last["step"] == 2 and last["config"]["text_mode"] == "token" and last["config"]["lr"] == 1e-4
    assert last["data"]["init_weights"]["from"].endswith("ag.pt")  # the init of the first start is kept
    # --rows: only that row's run exists
    assert sorted(p.name for p in (tmp_path / "runs").iterdir() if p.is_dir()) == ["token"]
    with pytest.raises(DechoiError, match="unknown row.*nope.*choose from token, token_adv, cross, full"):
        _run(_opts(tmp_path, inputs, "table5", rows=["nope"]), inputs)


def test_tables_are_written_with_their_rows_and_columns(tmp_path, inputs, trains):
    # one row first (as one of two processes splitting the rows): the others are empty, with a note
    part = _run(_opts(tmp_path, inputs, "decoupled", windows=2, rows=["chois"]), inputs)
    assert part.scored == ["chois"] and trains == ["scratch_chois"]
    md = (tmp_path / "results" / "decoupled.md").read_text()
    assert "| DecHOI TG 1 + AG 1 steps, guidance | 0 | - |" in md
    assert "Not scored yet: chois_guided (not scored yet), dechoi (run <tmp>/" in md
    res = _run(_opts(tmp_path, inputs, "decoupled", windows=2), inputs)
    assert res.scored == ["chois_guided", "dechoi", "dechoi_guided"] and res.cached == ["chois"]
    assert res.reused == ["scratch_chois"] and not res.skipped
    md = (tmp_path / "results" / "decoupled.md").read_text()
    header = md.splitlines()[2]
    assert [c.strip().split(" [")[0].split(" ↓")[0].split(" ↑")[0] for c in header.strip("|").split("|")] == \
        ["Method", "N"] + [c.header for c in ABLATION_COLUMNS]
    for label in ("GT (reference)", "CHOIS-style single network, 2 steps, no guidance",
                  "CHOIS-style single network, 2 steps, guidance", "DecHOI TG 1 + AG 1 steps, no guidance",
                  "DecHOI TG 1 + AG 1 steps, guidance"):
        assert f"| {label} | 2 |" in md
    assert "H_feet" not in header and "Budget (equal)" in md and "- Training, dechoi_guided (" in md
    assert "no path projection" in md and "Command: `dechoi eval ablation decoupled`" in md
    csv = (tmp_path / "results" / "decoupled.csv").read_text().splitlines()
    assert csv[0].split(",") == ["method", "num_sequences"] + [c.csv_header for c in ABLATION_COLUMNS]
    assert len(csv) == 6
    run = json.loads((tmp_path / "results" / "decoupled_run.json").read_text())["rows"]
    for name in ("chois", "dechoi"):
        assert math.isfinite(run[name]["scores"]["T_s_net"]) and math.isfinite(run[name]["scores"]["FS"])
    # the CHOIS-style row takes the guidance too: its guided scores differ
    assert run["chois"]["scores"]["MPJPE"] != run["chois_guided"]["scores"]["MPJPE"]
    # scores are kept: a re-run trains and scores nothing and writes the same rows, also after a weights file's
    # metadata was rewritten (scores are keyed by the network, not the file's bytes)
    ema = tmp_path / "runs" / "scratch_tg" / "ema.pt"
    payload = torch.load(ema, weights_only=True)
    payload["meta"]["note"] = "metadata rewritten"
    torch.save(payload, ema)
    trains.clear()
    again = _run(_opts(tmp_path, inputs, "decoupled", windows=2, train=False), inputs)
    assert trains == [] and again.cached == ["chois", "chois_guided", "dechoi", "dechoi_guided"]
    assert not again.scored
    assert (tmp_path / "results" / "decoupled.csv").read_text().splitlines()[1:] == csv[1:]


def test_eval_only_before_any_training_writes_no_table(tmp_path, inputs):
    res = _run(_opts(tmp_path, inputs, "table7", train=False, rows=["lambda_0.001"]), inputs)
    assert list(res.skipped) == ["lambda_0.001"] and res.skipped["lambda_0.001"].endswith("is not trained")
    assert not res.paths and not (tmp_path / "results").exists()  # a committed table is not emptied


@pytest.mark.parametrize("argv, match", [
    (["table9"], "invalid choice"),
    (["table5", "--train-only", "--eval-only"], "not allowed with"),
    (["table5", "--steps", "0"], "--steps"),
    (["table5", "--windows", "x"], "--windows"),
])
def test_cli_usage_errors_exit_2_in_one_line(tmp_path, capsys, argv, match):
    from dechoi_ros.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["eval", "ablation", *argv, "--data", str(tmp_path)])
    err = capsys.readouterr().err.strip()
    assert exc.value.code == 2 and match in err and "\n" not in err


@pytest.mark.parametrize("argv, match", [
    (["table5", "--rows", "nope"], "unknown row(s) nope"),
    (["decoupled", "--steps", "1"], "at least 2"),
    (["table5", "--data", "/nonexistent/dir"], "no such dataset folder"),
])
def test_cli_option_errors_exit_2_in_one_line(tmp_path, capsys, argv, match):
    from dechoi_ros.cli import main

    data = [] if "--data" in argv else ["--data", str(tmp_path)]
    assert main(["eval", "ablation", *argv, *data, "--runs", str(tmp_path / "runs"),
                 "--out-dir", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert match in err and "\n" not in err
    assert not (tmp_path / "runs").exists()


def test_the_chois_guidance_view_holds_the_networks_own_paths():
    """The AG hook on the CHOIS-style x0 moves the body, never the start frame, goal or the object / root paths."""
    from dechoi_ros.diffusion.masks import TRAJ_CHANNELS
    from dechoi_ros.evaluation.methods import HeldPathsView
    from dechoi_ros.guidance import make_guidance_hook
    from dechoi_ros.models.generators import make_generator

    data, lo, hi = window_tensors(2, frames=16, seed=2)
    gen = make_generator("chois", width=16, layers=1, heads=2, text_dim=16)
    gen.set_normalization(lo, hi)
    view = HeldPathsView(gen)
    mask = view.condition_mask(16)
    assert mask[:, list(TRAJ_CHANNELS)].all() and mask[0].all() and not mask[1:].all()
    x0 = data.batch(torch.arange(2))["features"] + 0.05 * torch.randn(2, 16, 216)
    out = make_guidance_hook(view, data.batch(torch.arange(2))["bps"], {"contact_gate": 5.0})(x0)
    assert torch.equal(out[..., list(TRAJ_CHANNELS)], x0[..., list(TRAJ_CHANNELS)]) and torch.equal(out[:, 0], x0[:, 0])
    assert (out - x0).abs().max() > 1e-5 and torch.isfinite(out).all()


def test_guidance_rows_of_a_table_config_are_checked():
    from dechoi_ros.evaluation.runner import TableConfig

    assert TableConfig().guided_methods() == ("linear", "dechoi", "oracle")
    assert TableConfig(guidance_rows=["chois", "dechoi"]).guided_methods() == ("chois", "dechoi")
    with pytest.raises(DechoiError, match="guidance_rows must be a list of chois"):
        TableConfig(guidance_rows=["gt"]).guided_methods()
