"""The lab: the studies that make the tables of ``results/``.

Each module is one study with an argparse command line (``python -m experiments.MODULE --help``). They read
run reports through the library (:func:`lerp.analysis.table.find_runs`, :func:`lerp.analysis.summary.load_reports`,
via :mod:`experiments.common`) and take every statistic from :mod:`lerp.analysis.stats`: one bootstrap
(:func:`~lerp.analysis.stats.stratified_bootstrap`), one mean +- sample standard deviation
(:func:`~lerp.analysis.stats.mean_std`) and one verdict, "beats the demonstrations with their progress"
(:func:`lerp.outcome.beats_with_progress`).

``experiments/manifest.json`` maps every kept file of ``results/`` to the command and inputs that make it, and
``python -m experiments.regenerate RESULTS_FOLDER`` (or ``--all``) remakes the tables whose inputs are committed.
The shell scripts beside the modules launch the long runs those tables are made from.
"""
