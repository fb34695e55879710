"""The recorder's faults: `riskmonitor record` SIGKILLed, and the disk full while it records.

Beside the node of a `faults.Rig`, a recorder process records the planner's token topics while
the planner feeds frames. After the fault the bag must hold every frame but those of the chunk
in flight (a prefix of what was sent, the rest at most one chunk), and it must still play:
`riskmonitor replay` plays it onto the node's topics and the node scores every frame it holds.
"""
from contextlib import contextmanager
import os
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np
from rclpy.serialization import serialize_message

from riskmonitor_ros import bag, tokens
from riskmonitor_ros.node_process import ros_env
from riskmonitor_bench.evaluation.faults import (D, MOTION, N_MODES, Outcome, PERIOD_S,
                                                 PLAN)

DISK_AGENTS = 50  # N_a of the disk-full fault's frames: ~9.6 kB of motion tokens each
FLUSH_S = 1.0  # the recorders' --flush-s: what they hold unwritten is at most this old


@contextmanager
def full_disk(path, size_bytes):
    """Yield (directory, how) where writing more than `size_bytes` fails.

    A tmpfs of that size where this process may mount one (root): writes fail with ENOSPC as on
    a full disk. Elsewhere RLIMIT_FSIZE of the recorder process (`preexec` below): EFBIG.
    """
    path.mkdir(parents=True, exist_ok=True)
    mounted = os.geteuid() == 0 and shutil.which('mount') and subprocess.run(
        ['mount', '-t', 'tmpfs', '-o', f'size={size_bytes}', 'tmpfs', str(path)],
        capture_output=True).returncode == 0
    try:
        yield path, 'tmpfs' if mounted else 'RLIMIT_FSIZE'
    finally:
        if mounted:
            subprocess.run(['umount', str(path)], check=True)


def limit_file_size(size_bytes):
    """Return a preexec_fn that caps the files a child writes at `size_bytes` (EFBIG past it)."""
    def preexec():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a failed write, not a killed process
        resource.setrlimit(resource.RLIMIT_FSIZE, (size_bytes, size_bytes))
    return preexec


def start_recorder(domain, out, chunk_bytes, preexec_fn=None):
    """Start `riskmonitor record PLAN MOTION --out OUT` in its own process."""
    argv = [sys.executable, '-m', 'riskmonitor_ros.cli.main', 'record', PLAN, MOTION,
            '--out', str(out), '--chunk-size', str(chunk_bytes), '--flush-s', str(FLUSH_S),
            '--quiet']
    return subprocess.Popen(argv, env=ros_env(domain), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL,
                            preexec_fn=preexec_fn)


def _recorder_endpoints(p):
    """Return the subscription endpoints of recorders on both token topics (their GIDs)."""
    return {tuple(info.endpoint_gid) for topic in (PLAN, MOTION)
            for info in p.node.get_subscriptions_info_by_topic(topic)
            if info.node_name == 'riskmonitor_record'}


def start_recording(p, domain, out, chunk_bytes, preexec_fn=None, timeout_s=60):
    """Start a recorder; return it once it has subscribed to both token topics.

    A recorder killed before stays in the graph until its DDS lease runs out, so the new one
    is told by endpoints that were not there before.
    """
    before = _recorder_endpoints(p)
    recorder = start_recorder(domain, out, chunk_bytes, preexec_fn)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and recorder.poll() is None:
        if len(_recorder_endpoints(p) - before) >= 2:
            return recorder
        p.spin(0.05)
    recorder.kill()
    raise RuntimeError(f'the recorder did not subscribe: {recorder.communicate()[1][-2000:]}')


def frame_bytes(n_agents):
    """Return the serialized size of one frame's two Image messages."""
    return sum(len(serialize_message(tokens.array_to_image(np.zeros(shape, np.float32), 0)))
               for shape in ((1, D), (n_agents * N_MODES, D)))


def play_into_node(rig, out, stamps):
    """Play the bag at 10x onto the node's topics; return (exit code, which of the bag's frame
    `stamps` the node scored)."""
    p = rig.planner
    with tempfile.TemporaryFile('w+') as log:  # read only on failure; a pipe could fill up
        player = subprocess.Popen(
            [sys.executable, '-m', 'riskmonitor_ros.cli.main', 'replay', str(out), '--rate',
             '10', '--wait-for', PLAN, '--delay', '0.3', '--quiet'], env=ros_env(rig.domain),
            stdout=subprocess.DEVNULL, stderr=log, text=True)
        p.wait_for(lambda: player.poll() is not None, 120)
        if player.poll() is None:
            player.kill()
        p.spin(0.5)
        return player.wait(), [s for s in stamps if s in p.scored]


def _after_the_fault(rig, out, outcome, sent, recorded):
    """Check the bag against the frames `sent` (of which `recorded` reached the recorder) and
    play it into the node; add the figures to outcome."""
    frames = [f.stamp_ns for f in bag.iter_frames(out, topics=(PLAN, MOTION),
                                                  allow_truncated=True)]
    code, played = play_into_node(rig, out, frames)
    rig.planner.feed(1.0)  # the planner's own stamps again (a forward jump after the replay)
    f = outcome.figures
    f.setdefault('lost_frames', []).append(recorded - len(frames))
    f.setdefault('prefix', []).append(frames == sent[:len(frames)])
    f.setdefault('played_and_scored', []).append(code == 0 and played == frames)
    outcome.alive &= rig.node.exited() is None


def _summary(outcome, chunk_bytes, n_agents):
    """Return the notes of a recorder fault; figures gain the bound of what may be lost."""
    f, size = outcome.figures, frame_bytes(n_agents)
    lost = np.array(f['lost_frames'])
    # The chunk in flight: a chunk is written once it holds more than chunk_bytes, or FLUSH_S
    # after the last write, so it is at most chunk_bytes and a message, or FLUSH_S of frames;
    # a frame split across it counts as lost too, and one more may be in DDS.
    f['bound_frames'] = min(int(np.ceil((chunk_bytes + size) / size)),
                            int(FLUSH_S / PERIOD_S)) + 2
    return (f'frames lost (recorded, not in the bag) p50 {np.percentile(lost, 50):.0f} / max '
            f'{lost.max()} ({lost.max() * size / 1024:.0f} KiB; the chunk in flight is at most '
            f'{chunk_bytes // 1024} KiB and a message or {FLUSH_S:g} s, bound '
            f'{f["bound_frames"]} frames); the bag a prefix of the frames sent: '
            f'{sum(f["prefix"])}/{len(lost)}; played into the node and every frame scored: '
            f'{sum(f["played_and_scored"])}/{len(lost)}')


def recorder_killed(rig, repeat, seconds=3.0, chunk_bytes=64 * 1024):
    """Record `seconds` of frames, SIGKILL the recorder while frames still come."""
    p, out = rig.planner, Outcome('recorder SIGKILL', repeat, lost=None)
    start = p.counters()
    for i in range(repeat):
        path = rig.workdir / f'killed_{i}'
        recorder = start_recording(p, rig.domain, path, chunk_bytes)
        sent = p.feed(seconds)
        recorder.send_signal(signal.SIGKILL)
        code = recorder.wait()
        if code != -signal.SIGKILL:
            raise RuntimeError(f'the recorder exited before the kill: {recorder.stderr.read()}')
        # What reached the recorder is not known after a kill: count every frame sent.
        _after_the_fault(rig, path, out, sent, len(sent))
    out.counters = p.counters_since(start)
    out.notes = _summary(out, chunk_bytes, 2) + ' (lost counts frames in DDS at the kill too)'
    return out


def disk_full(rig, repeat, size_bytes=256 * 1024, chunk_bytes=32 * 1024):
    """Record onto a file system of `size_bytes` until it is full; frames of DISK_AGENTS."""
    p = rig.planner
    out = Outcome('disk full while recording', repeat, lost=None)
    start, hows, lines = p.counters(), set(), []
    motion = np.zeros((DISK_AGENTS, N_MODES, D), np.float32)
    for i in range(repeat):
        with full_disk(rig.workdir / f'disk_{i}', size_bytes) as (disk, how):
            hows.add(how)
            path = disk / 'bag'
            recorder = start_recording(p, rig.domain, path, chunk_bytes, None if how == 'tmpfs'
                                       else limit_file_size(size_bytes))
            sent, deadline = [], time.monotonic() + 120
            while recorder.poll() is None and time.monotonic() < deadline:
                sent += p.feed(0.5, motion=motion + p.rng.normal(size=motion.shape) * 0.1)
            stdout, stderr = recorder.communicate(timeout=30)
            # One error line (the rest of stderr is rclpy's log of the topics it records).
            err = [line for line in stderr.splitlines() if line.startswith('riskmonitor ')]
            lines.append(err)
            if (recorder.returncode != 1 or len(err) != 1 or 'cannot write' not in err[0]
                    or 'Traceback' in stderr):
                raise RuntimeError(f'the recorder did not stop with one error line (exit '
                                   f'{recorder.returncode}): {stderr}')
            recorded = int(next(line for line in stdout.splitlines()
                                if line.startswith(PLAN + ':')).split()[1])
            _after_the_fault(rig, path, out, sent, recorded)
            shutil.rmtree(path, ignore_errors=True)
    out.counters = p.counters_since(start)
    out.figures['how'], out.figures['error_lines'] = sorted(hows), lines
    summary = _summary(out, chunk_bytes, DISK_AGENTS)
    out.notes = (f'{" and ".join(sorted(hows))} of {size_bytes // 1024} KiB; the recorder '
                 f'exits 1 with one line ({lines[0][0][:60]}...); {summary}')
    return out
