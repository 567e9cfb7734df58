"""Action families: proportions of sampled specs, instructions, object compatibility, split by subject."""
from collections import Counter

import numpy as np

from dechoi_ros.data.synthetic.families import FAMILIES, FAMILY_BY_NAME, family_weights
from dechoi_ros.data.synthetic.generate import sample_specs


def test_family_proportions_match_the_annotations():
    specs = sample_specs(600, seed=5)
    counts = Counter(s.family for s in specs)
    for fam, w in zip(FAMILIES, family_weights()):
        frac = counts[fam.name] / len(specs)
        # binomial standard error at n=600 is <= 1.9 %; allow ~3 sigma
        assert abs(frac - w) < 0.055, (fam.name, frac, w)
    assert abs(family_weights()[0] - 0.30) < 1e-9


def test_specs_are_deterministic_and_consistent():
    a, b = sample_specs(50, seed=11), sample_specs(50, seed=11)
    assert a == b
    assert sample_specs(50, seed=12) != a
    names = [s.seq_name for s in a]
    assert len(set(names)) == len(names)
    for s in a:
        assert s.obj_name in FAMILY_BY_NAME[s.family].objects
        assert s.seq_name.startswith(f"sub{s.subject}_{s.obj_name}_")
        assert s.text.endswith(".") and s.text[0].isupper()
        assert 1 <= s.subject <= 17


def test_unseen_style_uses_test_subjects():
    specs = sample_specs(30, seed=1, style="unseen")
    assert {s.subject for s in specs} <= {16, 17}
    assert all(s.style == "unseen" and "_unseen" in s.mesh_stem for s in specs)


def test_instruction_style_example():
    fam = FAMILY_BY_NAME["lift_move_put"]
    assert fam.phrasings[0].format(o="trashcan") == "Lift the trashcan, move the trashcan, and put down the trashcan."
    rng = np.random.default_rng(0)
    assert all(len(f.phrasings) >= 3 for f in FAMILIES)
    assert rng is not None
