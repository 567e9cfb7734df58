"""The evaluation runner: the motion-text evaluator's data, training and sanity checks, and the
results tables of the paper (Table 1 on the synthetic test subjects, Table 2 on unseen object styles).

Metrics themselves live in :mod:`dechoi_ros.metrics`; this package turns data and
generators into the arrays those metrics take, and the rows into files.
"""
