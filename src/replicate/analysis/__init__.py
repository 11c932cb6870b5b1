"""Analyses of an experiment's tables, shared by the experiments and the claims.

Pure functions of arrays and DataFrames (and of a node's parameters), below both
:mod:`replicate.experiments`, which produce the tables, and :mod:`replicate.claims`, which
judges them: so neither imports the other for them.

* :mod:`replicate.analysis.arms`: the arms (reward configurations) of an experiment;
* :mod:`replicate.analysis.body`: the body node's flatness margin, adaptation, Table 5's ratings
  and the sums per activity of the wearer;
* :mod:`replicate.analysis.buoy`: the buoy's quantile bands, representative run and the
  learning-time reduction with its CI.
"""
