"""`dechoi bench` forwards to the benchmark that owns each target."""
import json

import pytest

from dechoi_ros.cli import main


def test_bench_predictor_reports_latency_for_the_requested_agents(capsys):
    assert main(["bench", "predictor", "--agents", "3", "--calls", "5"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["agents"] == 3 and report["calls"] == 5
    assert 0 < report["predict_median_ms"] <= report["predict_p95_ms"]


def test_bench_rejects_unknown_targets(capsys):
    with pytest.raises(SystemExit) as err:
        main(["bench", "nonsense"])
    assert err.value.code == 2
    assert "invalid choice" in capsys.readouterr().err
