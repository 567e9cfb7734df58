"""The table runner on a tiny random pipeline and 4 fixture windows: every column finite, the GT row exact,
missing models reported as missing, files written; plus the pieces it relies on."""
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from dechoi_ros.data.layout import OBJ_POS, ROOT_POS
from dechoi_ros.evaluation.methods import METHODS, Generators, generate, linear_paths_metric
from dechoi_ros.evaluation.runner import TableConfig, run_table
from dechoi_ros.evaluation.testset import TestWindows
from dechoi_ros.metrics.table import COLUMNS

DATA = Path(__file__).parent / "data"
TINY = dict(width=32, layers=1, heads=2, text_dim=384, dropout=0.0, obj_dim=16)


@pytest.fixture(scope="module")
def windows():
    return TestWindows.load_fixture(DATA / "eval_test_windows.npz")


@pytest.fixture(scope="module")
def gens(windows):
    from dechoi_ros.models.generators import make_generator
    from dechoi_ros.models.pipeline import DecHOIPipeline
    from dechoi_ros.text import get_text_encoder

    torch.manual_seed(0)
    flat = torch.as_tensor(windows.features).reshape(-1, 216)
    lo, hi = flat.min(0).values - 0.5, flat.max(0).values + 0.5
    tg, ag, chois = (make_generator(k, **TINY) for k in ("tg", "ag", "ag"))
    for g in (tg, ag, chois):
        g.set_normalization(lo, hi)
    enc = get_text_encoder("minilm")
    return Generators(DecHOIPipeline(tg, ag, enc), chois, enc)


@pytest.fixture(scope="module")
def evaluator():
    from dechoi_ros.models.evaluator import EvaluatorConfig, MotionTextEvaluator

    torch.manual_seed(0)
    return MotionTextEvaluator(EvaluatorConfig(embed_dim=8, hidden=16)).eval()


@pytest.fixture(scope="module")
def result(windows, gens, evaluator, tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    cfg = TableConfig(name="tiny", title="tiny", steps=2, out_dir=str(out))
    return run_table(cfg, windows=windows, gens=gens, evaluator=evaluator, progress=False)


def test_every_row_and_column_is_finite(result):
    assert [r.method for r in result.rows] == list(METHODS.values())
    for row in result.rows:
        assert row.num_sequences == 4
        for col, value in zip(COLUMNS, row.display_values()):
            if col.paper or col.field == "F1_vtx":
                assert math.isfinite(value), f"{row.method}: {col.header} is {value}"


#: Which rows have a path network (T_s net) and an AG (T_s AG-obj) of their own.
_NETWORK_COLUMNS = {"gt": (False, False), "chois": (True, False), "linear": (False, True),
                    "dechoi": (True, True), "oracle": (False, True)}


def test_network_condition_columns_are_measured_where_a_network_predicts(result):
    """T_s net / T_e net: the path network's own x0 (TG, CHOIS-style); T_s AG-obj: the AG's own object channels;
    blank for the GT row and wherever the row has no such network; F1_vtx beside F1."""
    for method, row in zip(METHODS, result.rows):
        has_net, has_ag = _NETWORK_COLUMNS[method]
        for name in ("T_s_net", "T_e_net"):
            assert math.isfinite(getattr(row, name)) == has_net, (method, name)
        for name in ("T_s_ag", "T_e_ag"):
            assert math.isfinite(getattr(row, name)) == has_ag, (method, name)
        if has_net:  # an untrained network does not land on the conditions by itself
            assert row.T_s_net > 1e-3 and row.T_e_net > 1e-3
        assert 0.0 <= row.F1_vtx <= 1.0
    # (the GT row's F1_vtx is below 1 where a GT window has no contact with any vertex: F1 = 0 by convention)
    md = Path(result.paths["markdown"]).read_text()
    assert "T_s net [cm]" in md and "T_e AG-obj [cm]" in md and "F1_vtx" in md
    assert "0 by construction" in md and "R^T (v - c)" in md and "cm per frame" in md
    csv = Path(result.paths["csv"]).read_text().splitlines()
    header = csv[0].split(",")
    assert {"T_s_net_cm", "T_e_net_cm", "T_s_AG-obj_cm", "T_e_AG-obj_cm", "F1_vtx"} <= set(header)
    gt_cells = dict(zip(header, csv[1].split(",")))
    assert gt_cells["T_s_net_cm"] == "" and gt_cells["T_s_AG-obj_cm"] == "" and gt_cells["T_s_cm"] != ""


def test_network_errors_are_the_tg_and_ag_last_step_estimates(windows, gens):
    """generate(network_errors=...) on the DecHOI row: the TG's own last-step object path (its own ranges) and the
    AG's own object channels, at frame 0 / T-1 against the given start / goal."""
    from dechoi_ros.evaluation.methods import NETWORK_ERROR_KEYS

    errors: dict = {}
    generate("dechoi", gens, windows.features, windows.bps, windows.text, "ddim", 2, seed=0, network_errors=errors)
    assert set(errors) == set(NETWORK_ERROR_KEYS)
    pipe, f = gens.pipe, torch.as_tensor(windows.features)
    norm = pipe.normalize(f)
    raw: dict = {}
    pipe.generate(norm[:, 0], norm[:, -1, OBJ_POS], torch.as_tensor(windows.bps), list(windows.text),
                  sampler="ddim", steps=2, seed=0, text_features=gens.encoder().encode(list(windows.text)),
                  network_x0=raw)
    tg = raw["tg_metric"][..., :3]
    assert np.allclose(errors["T_s_net"], (tg[:, 0] - f[:, 0, OBJ_POS]).norm(dim=-1).numpy(), atol=1e-5)
    assert np.allclose(errors["T_e_net"], (tg[:, -1] - f[:, -1, OBJ_POS]).norm(dim=-1).numpy(), atol=1e-5)
    ag = raw["ag_metric"][..., OBJ_POS]
    assert np.allclose(errors["T_e_ag"], (ag[:, -1] - f[:, -1, OBJ_POS]).norm(dim=-1).numpy(), atol=1e-5)
    gt_errors: dict = {}
    generate("gt", gens, windows.features, windows.bps, windows.text, "ddim", 2, seed=0, network_errors=gt_errors)
    assert all(np.isnan(v).all() for v in gt_errors.values())


def test_ground_truth_row_is_exact(result):
    gt = result.rows[0]
    assert gt.T_s == 0 and gt.T_e == 0 and gt.MPJPE == 0 and gt.T_root == 0 and gt.T_obj == 0
    assert gt.F1 == 1 and gt.C_prec == 1 and gt.C_rec == 1
    assert gt.FID == pytest.approx(0, abs=1e-9)


def test_generated_rows_honour_start_and_goal_and_differ_from_gt(result):
    for row in result.rows[1:]:
        assert row.T_s < 0.02 and row.T_e < 0.02  # start frame and goal are inpainted
        assert row.MPJPE > 0.01  # an untrained network does not reproduce the ground truth


def test_files_are_written(result):
    md = Path(result.paths["markdown"]).read_text()
    assert "| GT (reference) | 4 |" in md and "Sampler: dpm, 2 steps" in md and "Wall time" in md
    csv = Path(result.paths["csv"]).read_text().splitlines()
    assert csv[0].startswith("method,num_sequences,T_s_cm") and len(csv) == 1 + len(METHODS)
    assert Path(result.paths["plot"]).stat().st_size > 10_000


def test_missing_models_are_reported_not_invented(windows, evaluator, tmp_path):
    cfg = TableConfig(name="gt_only", out_dir=str(tmp_path), methods=["gt", "chois", "dechoi"])
    res = run_table(cfg, windows=windows.subset([0, 1]), gens=Generators(), evaluator=evaluator, progress=False)
    assert [r.num_sequences for r in res.rows] == [2, 0, 0]
    assert all(math.isnan(v) for v in res.rows[1].display_values())
    assert any("CHOIS-style" in n and "not measured" in n for n in res.notes)


def test_linear_paths_go_straight_from_start_to_goal(windows):
    paths = linear_paths_metric(windows.features)
    f = windows.features
    assert np.allclose(paths[:, 0, :3], f[:, 0, OBJ_POS]) and np.allclose(paths[:, -1, :3], f[:, -1, OBJ_POS])
    assert np.allclose(paths[:, 0, 3:], f[:, 0, ROOT_POS])
    assert np.allclose(paths[:, :, 5], f[:, :1, ROOT_POS][:, :, 2])  # root height kept
    second = np.diff(paths, n=2, axis=1)
    assert np.abs(second).max() < 1e-9  # straight lines at constant speed


def test_oracle_follows_the_ground_truth_paths(windows, gens):
    out = generate("oracle", gens, windows.features, windows.bps, windows.text, "ddim", 2, seed=0)
    assert np.allclose(out[:, 1:, ROOT_POS], windows.features[:, 1:, ROOT_POS], atol=1e-4)
    assert np.allclose(out[..., OBJ_POS], windows.features[..., OBJ_POS], atol=1e-4)


def test_fixture_round_trip_is_exact_to_the_quantisation_step(windows, tmp_path):
    path = windows.save_fixture(tmp_path / "w.npz")
    again = TestWindows.load_fixture(path)
    assert np.abs(again.features - windows.features).max() < 1e-4
    assert again.obj_mesh == windows.obj_mesh and again.text == windows.text


def test_guidance_option_changes_only_the_guided_rows(windows, gens):
    from dechoi_ros.evaluation.methods import GUIDED_METHODS

    args = (gens, windows.features, windows.bps, windows.text, "ddim", 2)
    plain = generate("dechoi", *args, seed=0)
    off = generate("dechoi", *args, seed=0, guidance={"iterations": 0, "rest_reach": 0})
    guided = generate("dechoi", *args, seed=0, guidance={})
    assert np.array_equal(plain, off)  # a guidance that does nothing leaves the samples alone
    assert np.abs(guided - plain).max() > 1e-4
    # the tables guide the CHOIS-style row only when asked (TableConfig.guidance_rows); generate() then runs the
    # AG hook on that network's own x0, conditions kept
    assert "chois" not in GUIDED_METHODS and "chois" not in TableConfig(guidance=True).guided_methods()
    chois_plain = generate("chois", *args, seed=0)
    chois_guided = generate("chois", *args, seed=0, guidance={})
    assert np.abs(chois_guided - chois_plain).max() > 1e-4
    assert np.allclose(chois_guided[:, 0], windows.features[:, 0], atol=1e-4)


def test_guidance_setting_is_validated_in_one_line(tmp_path):
    from dechoi_ros.errors import DechoiError

    cfg = tmp_path / "bad.yaml"
    cfg.write_text("guidance: {step_size: -1}\n")
    with pytest.raises(DechoiError, match="step_size"):
        TableConfig.from_yaml(cfg)
    cfg.write_text("workers: 0\n")
    with pytest.raises(DechoiError, match="workers"):
        TableConfig.from_yaml(cfg)
    assert TableConfig(guidance=True).guidance_options()["iterations"] >= 1
    assert TableConfig().guidance_options() is None


def test_chois_row_uses_its_own_normalisation_and_the_start_goal_mask(windows, gens):
    """Samples honour the start frame and goal in the CHOIS generator's own units, nothing else."""
    out = generate("chois", gens, windows.features, windows.bps, windows.text, "ddim", 2, seed=0)
    f = windows.features
    assert np.allclose(out[:, 0], f[:, 0], atol=1e-4)
    assert np.allclose(out[:, -1, OBJ_POS], f[:, -1, OBJ_POS], atol=1e-4)
    assert np.abs(out[:, 1:-1, OBJ_POS] - f[:, 1:-1, OBJ_POS]).max() > 0.01  # paths are not given


@pytest.mark.slow
def test_worker_processes_score_exactly_like_the_main_process(windows):
    from dechoi_ros.evaluation.scoring import WindowJob, WindowScorer

    jobs = [WindowJob(windows.features[i][::-1].copy(), windows.features[i], windows.meta(i), windows.obj_mesh[i],
                      None) for i in range(2)]
    with WindowScorer(1) as one, WindowScorer(2) as two:
        for job in jobs:
            one.submit(job)
            two.submit(job)
        a, b = one.collect(), two.collect()
    for (ma, ja, _), (mb, jb, _) in zip(a, b):
        assert np.array_equal(ja, jb)
        assert all(ma[k] == mb[k] or (np.isnan(ma[k]) and np.isnan(mb[k])) for k in ma)
