"""Analyses over run folders, which they read through :mod:`lerp.pipeline`: reward-inference metrics,
``lerp analyze`` (Table 2, Figure 2), ``lerp summarize`` (Table 1's layout), ``lerp table`` (Table 1, Figure 1,
aggregates) and their statistics. Each run's own report is :mod:`lerp.pipeline.report`."""
