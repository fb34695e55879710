"""The node's fused monitor over real rclpy and Fast DDS: the planner's geometry topics as
optional inputs, paired by stamp with the tokens; a frame without them scored by the tokens
alone (said in ~/status) or refused, as geometry_inputs says; bad ones refused as bad tokens."""
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
import pytest
from ros_harness import (Client, D, diagnostic_values, motion_tokens, MOTION_TOPIC, N_MODES,
                         next_domain_id, PLAN_TOPIC, publish_frame, stamp, start_node)
from sensor_msgs.msg import Image
from std_msgs.msg import Float32
import torch

from riskmonitor_ros import fusion, tokens
from riskmonitor_ros.checkpoint import save_checkpoint
from riskmonitor_ros.frame_scorer import RiskScorer
from riskmonitor_ros.model import build_model, ModelConfig

NODE = '/riskmonitor'
N_STEPS = 6
# A fusion that leans on RBD over every mode: a frame with an agent on the plan is risky.
FUSION = fusion.Fusion(weights=[0.5, 3.0, 0.0, 0.0], bias=-1.0, mean=[0.0] * 4,
                       std=[1.0] * 4, sigma0=1.0, threshold=0.6)


def _checkpoint(path):
    torch.manual_seed(0)
    cfg = ModelConfig(d=D, n_modes=N_MODES, n_members=3, n_heads=4, ffn_dim=32, hidden_dim=16)
    save_checkpoint(path, build_model(cfg), 0.5, {'fusion': FUSION.to_dict()})
    return path


def _geometry(n_agents, on_plan):
    """Return {kind: array} of a straight plan and agents ahead, on the plan or 20 m aside."""
    plan = np.stack([np.arange(1, N_STEPS + 1) * 5.0, np.zeros(N_STEPS)], 1)
    y = 0.0 if on_plan else 20.0
    boxes = np.array([[15.0 + 5 * a, y, 4.5, 1.9, 0.0] for a in range(n_agents)]).reshape(-1, 5)
    trajectories = np.tile(boxes[:, None, None, :2], (1, N_MODES, N_STEPS, 1))
    return {fusion.WAYPOINTS: plan,
            fusion.TRAJECTORIES: trajectories.reshape(n_agents * N_MODES, N_STEPS * 2),
            fusion.MODE_SCORES: np.full((n_agents, N_MODES), 1 / N_MODES),
            fusion.BOXES: boxes}


class FusedRig:
    def __init__(self, tmp_path, geometry=True, **params):
        self.domain = next_domain_id()
        self.ckpt = _checkpoint(tmp_path / 'fused.safetensors')
        self.node = start_node(self.domain, self.ckpt, tmp_path, timeout_s=30.0, **params)
        self.client = Client(self.domain)
        self.risk = self.client.record(Float32, f'{NODE}/risk')
        self.status = self.client.record(DiagnosticArray, f'{NODE}/status')
        self.diag = self.client.record(DiagnosticArray, '/diagnostics')
        pub = self.client.node.create_publisher
        self.plan_pub, self.motion_pub = pub(Image, PLAN_TOPIC, 10), pub(Image, MOTION_TOPIC, 10)
        self.geometry_pubs = {k: pub(Image, f'/{k}', 10) for k in fusion.KINDS} if geometry \
            else {}
        pubs = [self.plan_pub, self.motion_pub, *self.geometry_pubs.values()]
        assert self.client.spin_until(
            lambda: all(p.get_subscription_count() > 0 for p in pubs) and len(self.diag) > 0,
            30), self.node.log()
        # The node looks for geometry publishers at each 1 Hz diagnostics tick: two ticks on,
        # it has seen this client's.
        ticks = len(self.diag)
        assert self.client.spin_until(lambda: len(self.diag) >= ticks + 2, 10), self.node.log()

    def frame(self, i, motion, geometry=None, geometry_first=False):
        def send_geometry():
            for kind, array in (geometry or {}).items():
                self.geometry_pubs[kind].publish(tokens.array_to_image(
                    np.asarray(array, np.float32).reshape(-1, np.shape(array)[-1]), stamp(i)))
        if geometry_first:
            send_geometry()
        publish_frame(self.plan_pub, self.motion_pub, stamp(i), np.zeros((1, D), np.float32),
                      motion)
        if not geometry_first:
            send_geometry()

    def frame_statuses(self):
        return [m for _, m in self.status
                if m.status[0].level in (DiagnosticStatus.OK, DiagnosticStatus.WARN)]

    def diag_value(self, key):
        return diagnostic_values(self.diag[-1][1]).get(key) if self.diag else None

    def close(self):
        self.client.close()
        return self.node.stop()


@pytest.fixture
def rigs(tmp_path):
    made = []

    def make(geometry=True, **params):
        # fp32 pinned: the node's auto precision is timed at start-up, the offline scorer's too
        made.append(FusedRig(tmp_path, geometry, **{'precision': 'fp32', **params}))
        return made[-1]
    yield make
    for rig in made:
        assert rig.close() == 0, rig.node.log()


def test_frames_with_geometry_are_fused_and_without_it_scored_by_the_tokens(rigs):
    rig = rigs(geometry_wait_s=0.3)
    frames = [(2, _geometry(2, on_plan=True), False), (1, _geometry(1, on_plan=False), True),
              (3, None, False)]  # the last: tokens only, released after the wait
    motions = [motion_tokens(n, seed=i) for i, (n, _, _) in enumerate(frames)]
    for i, ((_, geometry, first), motion) in enumerate(zip(frames, motions)):
        rig.frame(i, motion, geometry, geometry_first=first)
    assert rig.client.spin_until(lambda: len(rig.frame_statuses()) == 3, 10), rig.node.log()
    scorer = RiskScorer(rig.ckpt, precision='fp32')
    token_risks = [scorer.score(np.zeros(D, np.float32), m)[0] for m in motions]
    expected = []
    for (_, geometry, _), motion, token_risk in zip(frames, motions, token_risks):
        if geometry is None:
            expected.append(token_risk)
        else:
            g = fusion.check_geometry(geometry, N_MODES, n_agents=motion.shape[0])
            expected.append(float(FUSION.score(np.array([token_risk]), [g])[0]))
    assert [m.data for _, m in rig.risk] == pytest.approx(expected, abs=1e-5)
    assert expected[0] > FUSION.threshold > expected[1]  # the agent on the plan is seen
    values = [diagnostic_values(m) for m in rig.frame_statuses()]
    assert [v['inputs'] for v in values] == ['tokens+geometry', 'tokens+geometry', 'tokens']
    assert [float(v['token_risk']) for v in values] == pytest.approx(token_risks, abs=1e-5)
    assert [v['threshold'] for v in values] == ['0.600000', '0.600000', '0.500000']
    assert values[0]['brake'] == 'true'  # the fused risk, over the fused threshold
    # Geometry that breaks the contract is refused as a bad token message: counted, no risk.
    bad = _geometry(1, on_plan=True)
    bad[fusion.MODE_SCORES] = np.full((1, N_MODES), 1.5)
    rig.frame(3, motion_tokens(1, seed=9), bad)
    wrong_agents = _geometry(2, on_plan=True)
    rig.frame(4, motion_tokens(1, seed=10), wrong_agents)  # 2 boxes, 1 agent's tokens
    assert rig.client.spin_until(lambda: rig.diag_value('rejected_range') == '1'
                                 and rig.diag_value('rejected_shape') == '1', 10), rig.node.log()
    assert len(rig.risk) == 3


def test_required_geometry_refuses_a_frame_without_it(rigs):
    rig = rigs(geometry_inputs='required', geometry_wait_s=0.2, on_invalid='ignore')
    rig.frame(0, motion_tokens(1, seed=0))
    rig.frame(1, motion_tokens(1, seed=1), _geometry(1, on_plan=False))
    assert rig.client.spin_until(lambda: rig.diag_value('rejected_missing_geometry') == '1'
                                 and len(rig.risk) == 1, 10), rig.node.log()
    [status] = rig.frame_statuses()
    assert tokens.stamp_to_ns(status.header.stamp) == stamp(1)
    assert diagnostic_values(status)['inputs'] == 'tokens+geometry'


def test_without_geometry_publishers_token_frames_do_not_wait(rigs):
    # A fused checkpoint next to a stack that publishes no geometry: scored by the tokens at
    # once, not after geometry_wait_s.
    rig = rigs(geometry=False, geometry_wait_s=5.0)
    rig.frame(0, motion_tokens(1, seed=0))
    assert rig.client.spin_until(lambda: len(rig.frame_statuses()) == 1, 3), rig.node.log()
    values = diagnostic_values(rig.frame_statuses()[0])
    assert values['inputs'] == 'tokens' and float(values['latency_ms']) < 1000
