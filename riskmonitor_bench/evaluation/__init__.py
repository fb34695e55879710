"""The paper's evaluation: baselines, statistics, closed loop, report."""
