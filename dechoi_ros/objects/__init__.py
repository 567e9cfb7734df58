"""Objects: the procedural FullBodyManipulation catalog, mesh loading, BPS codes, SDF grids, surface queries.

Import from the submodules (``catalog``, ``bps``, ``sdf``, ``surface``); this
package keeps its import light so ``dechoi --help`` stays fast.
"""
