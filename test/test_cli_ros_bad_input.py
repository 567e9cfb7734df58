"""Bad input to the ROS verbs (launch, ros request, bench ros, bag, scenario): one line on stderr, exit code 2,
before any node starts or anything is written."""
from __future__ import annotations

import pytest

from dechoi_ros.cli import main

CASES = [
    ["launch", "--config", "/nonexistent/dechoi.yaml"],
    ["launch", "--nodes", "no_such_node"],
    ["launch", "--mode", "threads"],
    ["ros", "request", "--goal", "1"],
    ["ros", "request", "--object", "no_such_object"],
    ["ros", "request", "--goal", "nan", "0"],
    ["ros", "request", "--timeout", "-5"],
    ["bench", "ros", "--requests", "0"],
    ["bench", "ros", "--requests", "abc"],
    ["bench", "ros", "--modes", "threads"],
    ["bench", "ros", "--config", "/nonexistent.yaml"],
    ["bag", "info", "/nonexistent/bag"],
    ["scenario", "run", "/nonexistent/bag", "--out", "/nonexistent/out"],
]


def run(argv: list[str]) -> int:
    """The CLI's exit code, whether it returns it or argparse exits with it."""
    try:
        return main(argv)
    except SystemExit as stop:
        return int(stop.code)


@pytest.mark.parametrize("argv", CASES, ids=[" ".join(c) for c in CASES])
def test_bad_ros_verb_input_is_one_line_and_exit_2(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code = run(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and "error" in err[0] and "Traceback" not in err[0]
    assert list(tmp_path.iterdir()) == []  # nothing written
