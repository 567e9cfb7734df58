"""settings.repo_relative: committed reports name paths relative to the checkout, never the maker's machine."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

from hypothesis import given, settings, strategies as st

from dechoi_ros.settings import REPO_DIR, TMP_PLACEHOLDER, repo_relative

_part = st.text(alphabet="abcdefghijklmnopqrstuvwxyz0123456789_-.", min_size=1, max_size=12).filter(
    lambda s: s not in (".", "..")
)
_parts = st.lists(_part, min_size=1, max_size=5)


@settings(max_examples=60, deadline=None)
@given(_parts)
def test_inside_repo_is_relative_and_points_back(parts):
    path = REPO_DIR.joinpath(*parts)
    rel = repo_relative(path)
    assert not os.path.isabs(rel)
    assert "/work/" not in rel and str(REPO_DIR) not in rel
    assert REPO_DIR / rel == path
    assert repo_relative(str(path)) == rel


@settings(max_examples=60, deadline=None)
@given(_parts)
def test_temp_paths_get_a_placeholder(parts):
    for root in {tempfile.gettempdir(), "/tmp"}:
        path = Path(root).joinpath(*parts)
        if REPO_DIR in path.parents:
            continue
        rel = repo_relative(path)
        assert rel == TMP_PLACEHOLDER + "/" + "/".join(parts)
        assert not rel.startswith("/")


@settings(max_examples=60, deadline=None)
@given(_parts)
def test_other_paths_are_kept_as_given(parts):
    path = "/opt/elsewhere/" + "/".join(parts)
    assert repo_relative(path) == path


def test_edge_cases():
    assert repo_relative(REPO_DIR) == "."
    assert repo_relative("") == ""
    assert repo_relative(REPO_DIR / "a" / ".." / "b.pt") == "b.pt"
    assert repo_relative(Path(tempfile.gettempdir())) in (TMP_PLACEHOLDER, ".")


@settings(max_examples=40, deadline=None)
@given(_parts, _parts)
def test_paths_inside_free_text_are_made_relative(inside, in_tmp):
    from dechoi_ros.settings import repo_relative_text

    a, b = REPO_DIR.joinpath(*inside), Path("/tmp").joinpath(*in_tmp)
    text = f"dechoi train --data {a} --out {b} --other /opt/x{REPO_DIR}"
    out = repo_relative_text(text)
    assert out == f"dechoi train --data {'/'.join(inside)} --out <tmp>/{'/'.join(in_tmp)} --other /opt/x{REPO_DIR}"
    assert repo_relative_text(f"cd {REPO_DIR} && ls") == "cd . && ls"
