"""``dechoi objects``: the catalog listing, a rendered PNG, and one-line errors for bad input."""
from __future__ import annotations

import imageio.v3 as iio

from dechoi_ros.cli import main
from dechoi_ros.objects.catalog import OBJECT_NAMES


def test_list_names_every_object(capsys):
    assert main(["objects", "list"]) == 0
    out = capsys.readouterr().out
    for name in OBJECT_NAMES:
        assert name in out
    assert "1.20x0.70x0.76" in out  # the large table's size in metres


def test_show_writes_a_picture_of_the_object(tmp_path, capsys):
    out = tmp_path / "lamp.png"
    assert main(["objects", "show", "floorlamp", "--style", "unseen", "--seed", "2", "--out", str(out)]) == 0
    image = iio.imread(out)
    assert image.ndim == 3 and image.shape[0] > 200
    assert (image[..., :3] < 200).any(axis=-1).mean() > 0.01  # something other than white background was drawn
    assert str(out) in capsys.readouterr().out


def test_bad_name_and_bad_file_give_one_line_errors(tmp_path, capsys):
    assert main(["objects", "show", "sofa", "--out", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "unknown object 'sofa'" in err
    broken = tmp_path / "broken.obj"
    broken.write_text("not a mesh\n")
    assert main(["objects", "show", str(broken), "--out", str(tmp_path / "y.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(broken) in err
    assert not (tmp_path / "y.png").exists()
