"""The paper's Table 1 (Avg., Stdev. over nine trials; MuJoCo v2/v3 tasks and Atari, about 10M PPO steps), keyed by
this project's task ids and method names: what ``lerp table --paper`` puts beside a table, and the one place the
studies read the paper's returns from. Typed in from the paper's Table 1; a method the paper did not run on a task
is absent. The MuJoCo rows are of v2/v3 tasks, whose returns are not directly comparable with v5's."""

from __future__ import annotations

_COLUMNS = ("bc", "random", "drex", "giril", "gail", "less", "lerp")
_ROWS: dict[str, tuple[float | None, ...]] = {  # the paper's row, in its column order; None: not run
    "HalfCheetah-v5": (393.4, 48.8, -291.6, 82.7, 908.0, 461.5, None, None, -11.8, 22.5, 356.3, 482.5, 1106.8, 26.3),
    "Hopper-v5": (973.2, 11.6, 15.9, 8.9, 1541.1, 716.9, None, None, 1086.2, 569.0, 2347.0, 930.5, 2808.6, 471.4),
    "Ant-v5": (697.4, 24.6, -57.3, 98.7, 394.8, 173.6, None, None, 738.9, 65.0, 684.1, 25.6, 612.7, 26.2),
    "Walker2d-v5": (232.5, 42.8, 1.7, 5.4, 1493.9, 316.3, None, None, 296.4, 88.1, -7.1, 2.5, 1825.7, 234.8),
    "Humanoid-v5": (201.2, 14.1, 117.7, 26.9, 436.8, 201.8, None, None, 161.0, 1.9, 443.8, 83.2, 633.7, 107.3),
    "ALE/Enduro-v5": (113.5, 77.2, 0.0, 0.0, 565.0, 137.7, 0.5, 0.2, 52.8, 5.8, None, None, 704.4, 211.8),
    "ALE/KungFuMaster-v5": (8785.0, 4875.4, 450.0, 261.3, 9570.0, 3501.2, 18200.0, 4281.6, 1211.2, 196.5, None, None,
                            19520.0, 5625.4),
    "ALE/Pong-v5": (-13.0, 9.2, -20.2, 0.9, -20.6, 0.4, -15.5, 7.4, -20.6, 0.8, None, None, -8.2, 9.8),
    "ALE/Qbert-v5": (560.0, 69.5, 137.5, 121.6, 27967.5, 12629.1, 2370.0, 1496.9, 532.1, 24.0, None, None,
                     9622.5, 3790.3),
    "ALE/Seaquest-v5": (240.0, 70.2, 96.0, 60.9, 670.0, 51.5, 672.0, 65.8, 114.2, 9.7, None, None, 762.0, 26.0),
    "ALE/SpaceInvaders-v5": (187.5, 84.9, 134.0, 94.3, 618.5, 126.8, 705.5, 286.6, 179.1, 69.5, None, None,
                             936.0, 530.1),
    "ALE/MsPacman-v5": (300.0, 154.0, 150.0, 209.5, 690.0, 122.1, 552.0, 215.7, 172.4, 9.6, None, None, 758.0, 259.8),
}


def _cells(row: tuple[float | None, ...]) -> dict[str, tuple[float, float]]:
    pairs = zip(_COLUMNS, row[0::2], row[1::2], strict=True)
    return {m: (avg, std) for m, avg, std in pairs if avg is not None and std is not None}


TABLE1: dict[str, dict[str, tuple[float, float]]] = {task: _cells(row) for task, row in _ROWS.items()}
"""``TABLE1[task][method] = (avg, stdev)``."""
