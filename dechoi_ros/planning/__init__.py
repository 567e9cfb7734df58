"""dechoi_ros.planning: DynaPlan, the long-sequence planner of DecHOI.

Modules (import what you need; nothing heavy is imported here):

- ``scene``: seeded procedural indoor scenes, scene-mesh loading (z or y up)
- ``grid``: :class:`~dechoi_ros.planning.grid.SceneGrid`, body-band projection, inflation
- ``astar``: compiled (numba) A* with the DynaPlan cost, the static distance field
- ``risk``: risk maps from observed and predicted counterparts (points or Gaussians)
- ``obstacles``: moving counterparts and the circular-radius collision test
- ``prediction``: the predictor contract, the constant-velocity baseline, the registry
- ``dynaplan``: the detour-or-wait re-planner and ``simulate``
- ``scenarios``, ``bench``, ``plot``: benchmark cases, the benchmark, pictures
- ``predictor/``: Social-STGCNN (registers itself in the predictor registry)
"""
