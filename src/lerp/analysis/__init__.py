"""Analyses of runs: reward-inference metrics, ``lerp analyze`` (Table 2, Figure 2), ``lerp summarize``
(Table 1's layout) and each run's report."""
