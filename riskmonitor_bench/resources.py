"""Where the benchmark world's bundled files live: the planner weights, beside the monitor's."""
from pathlib import Path

from riskmonitor_ros.resources import DEFAULT_CHECKPOINT, SOURCE_BAGS

PLANNER_PATH = Path(__file__).resolve().parent / 'data' / 'planner.safetensors'

__all__ = ['DEFAULT_CHECKPOINT', 'PLANNER_PATH', 'SOURCE_BAGS']
