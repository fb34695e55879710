"""The benchmark world and the paper's evaluation of RiskMonitor (the `sim` extra)."""
