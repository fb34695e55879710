"""Run riskmonitor_node (or another ROS entry point) in a child process on one ROS domain.

The demo, the benchmark world's closed loop through ROS, the tests and the latency benchmark all
start the node this way: discovery on localhost only, the node's output in a log file, SIGINT
(as Ctrl-C) to stop it and SIGKILL if it hangs.

With RISKMONITOR_NODE_START=fork in the environment (the test suite sets it), riskmonitor_node
is forked from a server process that has imported the node's modules once (multiprocessing's
fork server) instead of a new interpreter importing torch at every start, 3 s of CPU on a
2-core AMD EPYC. The child is still a process of its own that runs the node's main() with its
own argv, environment and log; without the variable, `python -m riskmonitor_ros.node`.
"""
from contextlib import contextmanager
import multiprocessing
import multiprocessing.forkserver
import os
import signal
import subprocess
import sys
import tempfile

NODE_MODULE = 'riskmonitor_ros.node'
START_ENV = 'RISKMONITOR_NODE_START'  # 'fork': from the fork server (see the module's doc)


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


def _forked_node(argv, env, log_path):
    """The forked child: riskmonitor_node's main() with this argv, environment and log."""
    os.environ.clear()
    os.environ.update(env)
    log = os.open(log_path, os.O_WRONLY | os.O_APPEND)
    os.dup2(log, 1)
    os.dup2(log, 2)
    os.close(log)
    sys.argv = argv
    from riskmonitor_ros import node
    sys.exit(node.main())


class _ForkedProcess:
    """A multiprocessing.Process through the part of subprocess.Popen's API NodeProcess uses."""

    def __init__(self, argv, env, log_path):
        context = multiprocessing.get_context('forkserver')
        # One fork server per process: add the node to what the benchmark world's workers
        # preload rather than replace it (a server already running keeps its list).
        server = multiprocessing.forkserver._forkserver
        preload = list(getattr(server, '_preload_modules', []) or [])
        context.set_forkserver_preload(preload + [NODE_MODULE] * (NODE_MODULE not in preload))
        self._process = context.Process(target=_forked_node, args=(argv, env, log_path),
                                        name='riskmonitor_node', daemon=True)
        self._process.start()

    @property
    def pid(self):
        return self._process.pid

    @property
    def returncode(self):
        return self._process.exitcode

    def poll(self):
        return self._process.exitcode

    def wait(self, timeout=None):
        self._process.join(timeout)
        if self._process.exitcode is None:
            raise subprocess.TimeoutExpired('riskmonitor_node', timeout)
        return self._process.exitcode

    def send_signal(self, sig):
        os.kill(self._process.pid, sig)

    def kill(self):
        self._process.kill()


class NodeProcess:
    """A ROS node in a child process: riskmonitor_node unless `command` names another."""

    def __init__(self, domain_id, params=None, remaps=None, log_path=None, command=None,
                 extra_args=()):
        """command: the argv before `--ros-args` (default: python -m riskmonitor_ros.node)."""
        argv = list(command or [sys.executable, '-m', NODE_MODULE])
        argv += ros_args(params, remaps, extra_args)
        self.log_path = log_path
        forked = command is None and os.environ.get(START_ENV) == 'fork'
        if forked and not log_path:  # the child opens its log by name
            with tempfile.NamedTemporaryFile('w', suffix='.log', delete=False) as f:
                self._log_name = f.name
            self._log = open(self._log_name, 'w+')
        else:
            self._log_name = None
            self._log = open(log_path, 'w+') if log_path else tempfile.TemporaryFile('w+')
        self._final_log = None  # what the process printed, kept when stop() closes the file
        if forked:
            self.proc = _ForkedProcess(['riskmonitor_node', *argv[3:]], ros_env(domain_id),
                                       str(log_path or self._log_name))
        else:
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
            if self._log_name:
                os.unlink(self._log_name)
        return self.proc.returncode


@contextmanager
def node_process(domain_id, **kwargs):
    """Run a NodeProcess (its arguments) for the duration of a with block."""
    node = NodeProcess(domain_id, **kwargs)
    try:
        yield node
    finally:
        node.stop()
