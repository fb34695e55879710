"""Run riskmonitor_node (or another ROS entry point) in a child process on one ROS domain.

The demo, the benchmark world's closed loop through ROS, the tests and the latency benchmark all
start the node this way: discovery on localhost only, the node's output in a log file, SIGINT
(as Ctrl-C) to stop it and SIGKILL if it hangs.
"""
from contextlib import contextmanager
import os
import signal
import subprocess
import sys
import tempfile

NODE_MODULE = 'riskmonitor_ros.node'


def ros_env(domain_id, base=None):
    """Return the environment of a process on `domain_id`, discovery on localhost only."""
    env = dict(os.environ if base is None else base)
    env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    env.pop('ROS_LOCALHOST_ONLY', None)  # deprecated in Jazzy
    return env


def ros_args(params=None, remaps=None, extra_args=()):
    """Return `--ros-args` arguments: extra_args (a --params-file, say), then remaps, parameters.

    Parameters come last so that they override a parameters file.
    """
    args = ['--ros-args', *extra_args]
    for name, value in (remaps or {}).items():
        args += ['-r', f'{name}:={value}']
    for name, value in (params or {}).items():
        if isinstance(value, bool):
            text = str(value).lower()
        elif isinstance(value, float):
            text = repr(value)  # keeps floats floats ('1.0') and exact
        else:
            text = str(value)
        args += ['-p', f'{name}:={text}']
    return args


class NodeProcess:
    """A ROS node in a child process: riskmonitor_node unless `command` names another."""

    def __init__(self, domain_id, params=None, remaps=None, log_path=None, command=None,
                 extra_args=()):
        """command: the argv before `--ros-args` (default: python -m riskmonitor_ros.node)."""
        argv = list(command or [sys.executable, '-m', NODE_MODULE])
        argv += ros_args(params, remaps, extra_args)
        self.log_path = log_path
        self._log = open(log_path, 'w+') if log_path else tempfile.TemporaryFile('w+')
        self._final_log = None  # what the process printed, kept when stop() closes the file
        self.proc = subprocess.Popen(argv, env=ros_env(domain_id), stdout=self._log,
                                     stderr=subprocess.STDOUT)

    @property
    def pid(self):
        """Return the child's process id."""
        return self.proc.pid

    def exited(self):
        """Return the exit code if the process has exited, else None."""
        return self.proc.poll()

    def log(self):
        """Return what the process printed so far (also after stop())."""
        if self._final_log is not None:
            return self._final_log
        self._log.flush()
        self._log.seek(0)
        text = self._log.read()
        self._log.seek(0, os.SEEK_END)
        return text

    def log_tail(self, lines=20):
        """Return the last lines the process printed."""
        return ''.join(self.log().splitlines(keepends=True)[-lines:])

    def stop(self, timeout_s=20.0):
        """Stop the process with SIGINT, kill it if it hangs; return its exit code."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self._final_log is None:
            self._final_log = self.log()
            if self.proc.returncode == -signal.SIGKILL:
                self._final_log += f'\n[killed: no exit {timeout_s} s after SIGINT]\n'
            self._log.close()
        return self.proc.returncode


@contextmanager
def node_process(domain_id, **kwargs):
    """Run a NodeProcess (its arguments) for the duration of a with block."""
    node = NodeProcess(domain_id, **kwargs)
    try:
        yield node
    finally:
        node.stop()
