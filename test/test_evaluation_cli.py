"""``dechoi eval``: verbs are registered and bad input gives a one-line error, not a traceback."""

from dechoi_ros.cli import build_parser, main


def test_eval_verbs_parse():
    parser = build_parser()
    args = parser.parse_args(["eval", "table1", "--data", "D", "--methods", "gt,dechoi", "--limit", "3"])
    assert args.table == "table1" and args.methods == "gt,dechoi" and args.limit == 3
    args = parser.parse_args(["eval", "train-evaluator", "--data", "D", "--max-minutes", "1"])
    assert args.max_minutes == 1.0


def test_missing_data_folder_is_a_one_line_error(tmp_path, capsys):
    code = main(["eval", "table1", "--data", str(tmp_path / "nowhere"), "--out-dir", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2 and "nowhere" in err and "Traceback" not in err


def test_unknown_method_is_rejected(tmp_path, capsys):
    code = main(["eval", "table2", "--data", str(tmp_path), "--methods", "gt,magic"])
    assert code == 2 and "magic" in capsys.readouterr().err


def test_sanity_needs_exactly_one_source(capsys):
    assert main(["eval", "sanity"]) == 2
    assert "exactly one" in capsys.readouterr().err


def test_speed_and_guidance_options_parse():
    parser = build_parser()
    args = parser.parse_args(["eval", "table1", "--workers", "2", "--batch-size", "64", "--guidance"])
    assert args.workers == 2 and args.batch_size == 64 and args.guidance is True
    assert parser.parse_args(["eval", "table2", "--no-guidance"]).guidance is False
    assert parser.parse_args(["eval", "table2"]).guidance is None  # the config decides


def test_guidance_and_foot_lock_flags_keep_the_config_mapping(tmp_path):
    from dechoi_ros.cli.eval import _switch

    cfg = tmp_path / "t.yaml"
    cfg.write_text("guidance: {iterations: 2}\nfoot_lock: {stride: 0.2}\n")
    assert _switch(True, str(cfg)) == {"iterations": 2}
    assert _switch(False, str(cfg)) is False and _switch(None, str(cfg)) is None
    assert _switch(True, str(tmp_path / "missing.yaml")) is True
    assert _switch(True, str(cfg), "foot_lock") == {"stride": 0.2}
    parser = build_parser()
    assert parser.parse_args(["eval", "table1", "--foot-lock"]).foot_lock is True
    assert parser.parse_args(["eval", "table1", "--no-foot-lock"]).foot_lock is False
    assert parser.parse_args(["eval", "table1"]).foot_lock is None
