"""Balance the safety-critical test set the way the paper's appendix does: an integer program.

From preliminary runs, scene i yields on average t_i frames and c_i collision frames per run.
Choose run counts r_i that minimise the largest difference D between any two scenes' counts,
subject to r_i >= min_runs, a collision-frame share within [low, high] and sum r_i <= max_runs
(the paper: 45 runs, 46-54 %, 1200 runs). Among the solutions with the smallest D the fewest
runs are taken (the paper leaves the tie open; fewer runs are cheaper to simulate).
Solved exactly by scipy's MILP solver (HiGHS).
"""
from dataclasses import dataclass

import numpy as np
from scipy.optimize import Bounds, LinearConstraint, milp


@dataclass
class Balance:
    """The integer program's solution."""

    runs: np.ndarray  # (S,) int, runs per scene
    spread: int  # D, the largest difference between two scenes' run counts
    collision_share: float  # expected share of collision frames

    def to_dict(self, scenes=None):
        """Return a JSON-ready dict; `scenes` names the run counts."""
        runs = self.runs.tolist()
        return {'runs': dict(zip(scenes, runs)) if scenes is not None else runs,
                'spread': self.spread, 'collision_share': self.collision_share}


def balance_runs(frames_per_run, collisions_per_run, min_runs=45, low=0.46, high=0.54,
                 max_runs=1200):
    """Return the Balance of scenes with t_i frames and c_i collision frames per run.

    Raises ValueError when no run counts satisfy the constraints.
    """
    t = np.asarray(frames_per_run, dtype=np.float64)
    c = np.asarray(collisions_per_run, dtype=np.float64)
    if t.shape != c.shape or t.ndim != 1 or t.size == 0:
        raise ValueError('frames and collisions per run must be equal-length, non-empty lists')
    if np.any(t <= 0) or np.any(c < 0) or np.any(c > t):
        raise ValueError('each scene needs frames per run > 0 and 0 <= collisions <= frames')
    if not 0.0 <= low <= high <= 1.0:
        raise ValueError(f'need 0 <= low <= high <= 1, got {low}, {high}')
    n = t.size
    # Variables x = (r_1 .. r_n, D); D first, then a tie-break on the total that can never
    # outweigh one unit of D (the total is at most max_runs).
    cost = np.r_[np.full(n, 1.0 / (max_runs + 1)), 1.0]
    rows, lower, upper = [], [], []
    for i in range(n):
        for j in range(n):
            if i != j:  # r_i - r_j - D <= 0
                row = np.zeros(n + 1)
                row[i], row[j], row[n] = 1.0, -1.0, -1.0
                rows.append(row)
                lower.append(-np.inf)
                upper.append(0.0)
    rows += [np.r_[c - low * t, 0.0], np.r_[c - high * t, 0.0], np.r_[np.ones(n), 0.0]]
    lower += [0.0, -np.inf, -np.inf]
    upper += [np.inf, 0.0, float(max_runs)]
    result = milp(cost, constraints=LinearConstraint(np.array(rows), lower, upper),
                  integrality=np.ones(n + 1),
                  bounds=Bounds(np.r_[np.full(n, float(min_runs)), 0.0],
                                np.r_[np.full(n, float(max_runs)), float(max_runs)]))
    if result.status != 0 or result.x is None:
        share = c / t
        raise ValueError(
            f'no run counts give a collision share in [{low:.2f}, {high:.2f}] with at least '
            f'{min_runs} runs per scene and at most {max_runs} runs (per-scene shares '
            f'{np.round(share, 3).tolist()}; solver: {result.message})')
    runs = np.rint(result.x[:n]).astype(int)
    return Balance(runs, int(runs.max() - runs.min()), float(c @ runs / (t @ runs)))
