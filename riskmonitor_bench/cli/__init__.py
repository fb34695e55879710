"""The `riskmonitor sim` and `riskmonitor bench` verbs."""
