"""Balance the safety-critical test set the way the paper's appendix does: an integer program.

The paper runs every scene 100 times, assumes each run of scene i yields t_i frames and c_i
collision frames, and chooses run counts r_i that minimise the largest difference D between
two scenes' counts, subject to r_i >= 45, a collision-frame share within [46 %, 54 %] and
sum r_i <= 1200; then it simulates those runs anew, whose share can miss the band.

We keep the objective and the constraints but drop the constant-rate assumption: the runs are
the preliminary runs themselves, scene i contributes its first r_i runs (in their seeded order,
no run is picked by its outcome), and the integer program sees their exact frame and
collision-frame counts, so the set it chooses has a share inside the band by construction.
One binary variable per (scene, prefix length) encodes r_i. Among the solutions with the
smallest D the most runs are taken (the paper leaves the tie open; the runs are simulated
already, and more of them narrow the confidence intervals).
Solved exactly by scipy's MILP solver (HiGHS).
"""
from dataclasses import dataclass

import numpy as np

from riskmonitor_ros.extras import missing_extra

try:
    from scipy.optimize import Bounds, LinearConstraint, milp
except ModuleNotFoundError as error:
    raise missing_extra('sim', 'the balanced critical test set', error) from error


@dataclass
class Balance:
    """The integer program's solution."""

    runs: np.ndarray  # (S,) int, runs per scene (a prefix of each scene's runs)
    spread: int  # D, the largest difference between two scenes' run counts
    collision_share: float  # share of collision frames of the chosen runs
    frames: int  # frames of the chosen runs

    def to_dict(self, scenes=None):
        """Return a JSON-ready dict; `scenes` names the run counts."""
        runs = self.runs.tolist()
        return {'runs': dict(zip(scenes, runs)) if scenes is not None else runs,
                'spread': self.spread, 'collision_share': self.collision_share,
                'frames': self.frames}


def _check(frames, collisions, min_runs, low, high):
    if len(frames) != len(collisions) or not frames:
        raise ValueError('need per-run frames and collision frames for at least one scene')
    scenes = []
    for t, c in zip(frames, collisions):
        t, c = np.asarray(t, dtype=np.float64), np.asarray(c, dtype=np.float64)
        if t.shape != c.shape or t.ndim != 1:
            raise ValueError('each scene needs as many collision counts as runs')
        if np.any(t <= 0) or np.any(c < 0) or np.any(c > t):
            raise ValueError('each run needs frames > 0 and 0 <= collision frames <= frames')
        if t.size < min_runs:
            raise ValueError(f'a scene has {t.size} runs, fewer than min_runs = {min_runs}')
        scenes.append((t, c))
    if not 0.0 <= low <= high <= 1.0:
        raise ValueError(f'need 0 <= low <= high <= 1, got {low}, {high}')
    return scenes


def balance_runs(frames, collisions, min_runs=45, low=0.46, high=0.54, max_runs=1200):
    """Return the Balance of scenes given each run's frames and collision frames, in run order.

    frames[i][k], collisions[i][k]: frames and collision frames of run k of scene i. Raises
    ValueError when no prefixes satisfy the constraints.
    """
    scenes = _check(frames, collisions, min_runs, low, high)
    # Variables: x[i, r] for r = min_runs .. n_i (scene i keeps its first r runs), then D.
    options = [np.arange(min_runs, t.size + 1) for t, _ in scenes]
    offsets = np.r_[0, np.cumsum([o.size for o in options])]
    n = int(offsets[-1]) + 1
    d_col = n - 1
    rows, lower, upper = [], [], []

    def add(row, lo, hi):
        rows.append(row)
        lower.append(lo)
        upper.append(hi)

    count_rows, share_low, share_high, total = [], np.zeros(n), np.zeros(n), np.zeros(n)
    for i, ((t, c), r) in enumerate(zip(scenes, options)):
        cols = slice(offsets[i], offsets[i + 1])
        one = np.zeros(n)
        one[cols] = 1.0
        add(one, 1.0, 1.0)  # exactly one prefix length per scene
        count = np.zeros(n)
        count[cols] = r
        count_rows.append(count)
        cum_t, cum_c = np.cumsum(t)[r - 1], np.cumsum(c)[r - 1]
        share_low[cols] = cum_c - low * cum_t
        share_high[cols] = cum_c - high * cum_t
        total[cols] = r
    for i, ri in enumerate(count_rows):
        for j, rj in enumerate(count_rows):
            if i != j:  # r_i - r_j - D <= 0
                row = ri - rj
                row[d_col] = -1.0
                add(row, -np.inf, 0.0)
    add(share_low, 0.0, np.inf)
    add(share_high, -np.inf, 0.0)
    add(total, -np.inf, float(max_runs))
    # D first, then a tie-break towards more runs that can never outweigh one unit of D.
    cost = -total / (max_runs + 1)
    cost[d_col] = 1.0
    upper_bounds = np.ones(n)
    upper_bounds[d_col] = np.inf
    result = milp(cost, constraints=LinearConstraint(np.array(rows), lower, upper),
                  integrality=np.ones(n), bounds=Bounds(np.zeros(n), upper_bounds))
    if result.status != 0 or result.x is None:
        shares = [round(float(c.sum() / t.sum()), 3) for t, c in scenes]
        raise ValueError(
            f'no run counts give a collision share in [{low:.2f}, {high:.2f}] with at least '
            f'{min_runs} runs per scene and at most {max_runs} runs (per-scene shares '
            f'{shares}; solver: {result.message})')
    x = np.rint(result.x).astype(int)
    runs = np.array([int(options[i][np.argmax(x[offsets[i]:offsets[i + 1]])])
                     for i in range(len(scenes))])
    chosen_t = sum(t[:r].sum() for (t, _), r in zip(scenes, runs))
    chosen_c = sum(c[:r].sum() for (_, c), r in zip(scenes, runs))
    return Balance(runs, int(runs.max() - runs.min()), float(chosen_c / chosen_t),
                   int(chosen_t))
