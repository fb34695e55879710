"""Perception-error model: what the planner sees of the simulator's ground truth.

Ground truth in the ego frame is degraded the way a camera detector and tracker degrade it:
a field of view limited in range, misses whose probability grows with distance, position noise
growing with distance, heading, speed and size noise, Poisson false detections, and latency
(the measurement is `latency_s` old: the relative position lags by relative velocity x latency).
"""
from dataclasses import asdict, dataclass

import numpy as np


@dataclass
class PerceptionConfig:
    """Perception error parameters; defaults are roughly those of camera-based BEV detectors."""

    range_ahead_m: float = 80.0
    range_behind_m: float = 30.0
    range_side_m: float = 40.0
    max_agents: int = 16  # the nearest detections are kept, like a tracker's query budget
    position_noise_m: float = 0.25  # standard deviation at distance 0 ...
    position_noise_per_m: float = 0.01  # ... growing by this per metre of distance
    heading_noise_rad: float = 0.05
    speed_noise_mps: float = 0.5
    size_noise_m: float = 0.15
    miss_prob_near: float = 0.03  # miss probability at distance 0 ...
    miss_prob_far: float = 0.25  # ... rising linearly to this at range_ahead_m
    false_per_frame: float = 0.15  # Poisson rate of false detections
    latency_s: float = 0.15

    def to_dict(self):
        """Return the parameters as a dict."""
        return asdict(self)


@dataclass
class PerceivedScene:
    """Detections in the ego frame (x forward, y to the simulator's +y side of the ego)."""

    boxes: np.ndarray  # (N_a, 5) x, y, length, width, heading
    velocity: np.ndarray  # (N_a, 2) m/s, ego frame
    source: np.ndarray  # (N_a,) id of the true agent, -1 for a false detection

    def __len__(self):
        return self.boxes.shape[0]


def to_ego_frame(xy, heading, ego_xy, ego_heading):
    """Return world positions and headings in the ego frame of (ego_xy, ego_heading)."""
    c, s = np.cos(ego_heading), np.sin(ego_heading)
    d = np.asarray(xy, dtype=np.float64) - ego_xy
    local = np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)
    return local, wrap_angle(np.asarray(heading) - ego_heading)


def wrap_angle(angle):
    """Return angles wrapped to [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def _in_view(xy, cfg):
    return ((xy[:, 0] <= cfg.range_ahead_m) & (xy[:, 0] >= -cfg.range_behind_m)
            & (np.abs(xy[:, 1]) <= cfg.range_side_m))


def perceive(states, ego_xy, ego_heading, ego_speed, rng, cfg=PerceptionConfig()):
    """Return the PerceivedScene of true AgentStates seen from the ego, errors drawn by rng."""
    xy, heading = to_ego_frame(states.xy, states.heading, ego_xy, ego_heading)
    true_velocity = states.speed[:, None] * np.stack([np.cos(heading), np.sin(heading)], -1)
    # Latency: the measurement shows the relative position latency_s ago.
    xy = xy - (true_velocity - np.array([ego_speed, 0.0])) * cfg.latency_s
    distance = np.linalg.norm(xy, axis=1)
    miss = cfg.miss_prob_near + (cfg.miss_prob_far - cfg.miss_prob_near) * np.clip(
        distance / cfg.range_ahead_m, 0.0, 1.0)
    keep = _in_view(xy, cfg) & (rng.random(len(distance)) >= miss)
    n = int(keep.sum())
    sigma = cfg.position_noise_m + cfg.position_noise_per_m * distance[keep]
    boxes = np.zeros((n, 5))
    boxes[:, :2] = xy[keep] + rng.normal(size=(n, 2)) * sigma[:, None]
    boxes[:, 2:4] = np.maximum(states.size[keep] + rng.normal(0, cfg.size_noise_m, (n, 2)), 0.5)
    boxes[:, 4] = wrap_angle(heading[keep] + rng.normal(0, cfg.heading_noise_rad, n))
    speed = np.maximum(states.speed[keep] + rng.normal(0, cfg.speed_noise_mps, n), 0.0)
    vel = speed[:, None] * np.stack([np.cos(boxes[:, 4]), np.sin(boxes[:, 4])], axis=-1)
    source = states.ids[keep]
    n_false = int(rng.poisson(cfg.false_per_frame))
    if n_false:
        ghost = np.zeros((n_false, 5))
        ghost[:, 0] = rng.uniform(-cfg.range_behind_m, cfg.range_ahead_m, n_false)
        ghost[:, 1] = rng.uniform(-cfg.range_side_m, cfg.range_side_m, n_false)
        ghost[:, 2:4] = [4.5, 1.9]
        ghost[:, 4] = rng.uniform(-np.pi, np.pi, n_false)
        ghost_speed = rng.uniform(0.0, 10.0, n_false)
        ghost_vel = ghost_speed[:, None] * np.stack([np.cos(ghost[:, 4]), np.sin(ghost[:, 4])],
                                                    axis=-1)
        boxes = np.concatenate([boxes, ghost])
        vel = np.concatenate([vel, ghost_vel])
        source = np.concatenate([source, np.full(n_false, -1, dtype=np.int64)])
    order = np.argsort(np.linalg.norm(boxes[:, :2], axis=1), kind='stable')[:cfg.max_agents]
    return PerceivedScene(boxes[order], vel[order], source[order].astype(np.int64))
