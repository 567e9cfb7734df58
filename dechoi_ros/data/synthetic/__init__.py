"""Procedural FullBodyManipulation-style interactions (the stand-in for the real capture data).

Pipeline, one module per concern:

- :mod:`.families`   action families, their proportions, objects and instruction phrasings
- :mod:`.subjects`   17 subjects (mannequin betas), rest skeleton and foot geometry
- :mod:`.timeline`   per-frame pelvis path, object pose (attached to the body or free), hand engagement
- :mod:`.scripts`    one script per family: walk up, reach, grasp on the surface, manipulate, release, step back
- :mod:`.locomotion` footsteps with planted feet, swing arcs, kicks
- :mod:`.ik`, :mod:`.posing`  analytic two-bone IK and whole-body posing (exact FK consistency)
- :mod:`.compose`    spec -> timeline -> pose -> FBM record (SMPL-X parameters)
- :mod:`.checks`     physical sanity checks run on every sequence (failures are regenerated)
- :mod:`.generate`   deterministic parallel generation and writing in the FBM file layout

``dechoi data synth --out DIR --sequences N --seed S [--workers 2] [--style unseen]``
"""
