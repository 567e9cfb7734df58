"""``dechoi predictor``: evaluation of the shipped weights and one-line errors."""
import pytest

from dechoi_ros.cli import main
from dechoi_ros.settings import eth_ucy_root


@pytest.mark.skipif(not (eth_ucy_root() / "hotel" / "test").is_dir(),
                    reason=f"ETH/UCY data not found at {eth_ucy_root()} (set DECHOI_ETH_UCY)")
def test_eval_shipped_hotel(capsys):
    assert main(["predictor", "eval", "--split", "hotel"]) == 0
    line = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("hotel")][0]
    ade, fde = (float(x) for x in line.split()[1:3])
    assert 0.1 < ade < 0.45 and ade < fde < 0.8  # the paper's Social-STGCNN: 0.49 / 0.85


def test_missing_weights_and_data_are_one_line_errors(tmp_path, capsys, monkeypatch):
    assert main(["predictor", "eval", "--split", "eth", "--weights", str(tmp_path)]) == 2
    assert "no weights for split eth" in capsys.readouterr().err
    monkeypatch.setenv("DECHOI_ETH_UCY", str(tmp_path / "nowhere"))
    assert main(["predictor", "train", "--split", "eth", "--epochs", "1", "--out", str(tmp_path)]) == 2
    assert "missing ETH/UCY folder" in capsys.readouterr().err
