"""Work past one machine on a Ray cluster: connect, run tasks in order, count progress.

The only module that imports ray (the `cluster` extra), and only when a cluster is asked for
(`--ray`). What runs on the cluster is the same code the local worker processes run: a task
calls an initializer once per worker process (the checkpoint or the planner, loaded and made
ready once, then cached there) and then its function on one item. Results come back in item
order. A worker process that dies (killed, out of memory, a node lost) is replaced and its task
run again by Ray (MAX_RETRIES); an error raised by the function itself is not retried: it is
either raised here or, with errors='return', handed back in the item's place so that the other
items still finish.

Bags and planner weights are read by path inside the tasks: on a multi-node cluster the paths
must name the same files on every node (shared storage; docs/scale.md).
"""
import logging

from riskmonitor_ros.extras import missing_extra

AUTO = 'auto'
MAX_RETRIES = 3  # Ray's default for system failures, stated: a lost worker's task runs again
POLL_S = 0.2  # how often the progress bar moves while a result is awaited
_STATE = {}  # per worker process: the key of the initializer that ran there


class ClusterError(RuntimeError):
    """The cluster could not be reached, or lost a task past its retries."""


def _ray():
    import ray  # the cluster extra

    return ray


class RayCluster:
    """A connection to a Ray cluster: `auto` or an address (ray.init's `address`).

    auto: the cluster of RAY_ADDRESS or of the latest `ray start` on this machine, else a new
    one on this machine with a CPU a core (ray.init() without an address).
    """

    def __init__(self, address=AUTO, what='--ray'):
        try:
            ray = _ray()
        except ModuleNotFoundError as err:
            raise missing_extra('cluster', what, err) from None
        self.address = address
        if not ray.is_initialized():
            try:
                ray.init(address=None if address == AUTO else address, include_dashboard=False,
                         logging_level=logging.WARNING, log_to_driver=False)
            except (ConnectionError, ValueError, RuntimeError) as err:
                raise ClusterError(f'{what} {address}: cannot connect to the Ray cluster: '
                                   f'{_first_line(err)}') from None
        self.cpus = max(1, int(ray.cluster_resources().get('CPU', 1)))

    def describe(self):
        """Return what the summary records of the cluster."""
        return {'address': self.address, 'cpus': self.cpus}

    def imap(self, fn, items, initializer, initargs, errors='raise', window=None, tick=None):
        """Yield fn(item) for every item, in order, from tasks of one CPU each.

        Every worker process runs initializer(*initargs) before its first task (once per
        initializer and arguments: a cached object). errors='return' yields the exception of an
        item whose fn raised instead of raising it (Ray's wrapper removed). At most `window`
        tasks (default 2 a CPU) are ahead of the consumer, so a slow consumer holds a bounded
        number of results. tick() is called every POLL_S while a result is awaited (a progress
        bar's refresh).
        """
        ray = _ray()
        items = list(items)
        window = window or 2 * self.cpus
        shared = ray.put((initializer, initargs))
        key = shared.hex()
        task = ray.remote(_call).options(num_cpus=1, max_retries=MAX_RETRIES,
                                         retry_exceptions=False)
        pending = [task.remote(key, [shared], fn, item) for item in items[:window]]
        try:
            for i in range(len(items)):
                if i + window < len(items):
                    pending.append(task.remote(key, [shared], fn, items[i + window]))
                if tick is not None:
                    while not ray.wait([pending[i]], timeout=POLL_S)[0]:
                        tick()
                yield _result(pending[i], errors)
                pending[i] = None  # its result is the consumer's now
        finally:
            for ref in pending:  # the consumer stopped early or an error rose: stop the rest
                if ref is not None:
                    ray.cancel(ref, force=True)

    def counter(self):
        """Return a FrameCounter: tasks add to it, this process reads it (a progress bar)."""
        return FrameCounter(_ray().remote(_Count).options(num_cpus=0).remote())


def _result(ref, errors):
    """Return a task's result; its function's own error is raised, or returned (errors)."""
    ray = _ray()
    try:
        return ray.get(ref)
    except ray.exceptions.RayTaskError as err:  # the function's own error
        cause = err.cause if isinstance(err.cause, Exception) else ClusterError(_first_line(err))
        cause.__cause__ = err  # Ray's error, with the task's own traceback, shown beneath
    except ray.exceptions.RayError as err:  # a lost worker or node, past MAX_RETRIES
        cause = ClusterError(f'a Ray task failed after {MAX_RETRIES} retries: '
                             f'{_first_line(err)}')
    if errors == 'return':
        return cause
    raise cause


def _first_line(err):
    return (str(err).strip().splitlines() or [type(err).__name__])[0]


def _call(key, shared, fn, item):
    """A task: the worker's initializer if it has not run here yet, then fn(item)."""
    if _STATE.get('key') != key:
        initializer, initargs = _ray().get(shared[0])  # boxed in a list: not resolved by Ray
        initializer(*initargs)
        _STATE['key'] = key
    return fn(item)


class _Count:
    """A Ray actor holding a count."""

    def __init__(self):
        self.value = 0

    def add(self, n):
        self.value += n

    def get(self):
        return self.value


class FrameCounter:
    """A count shared by the tasks and the parent: update(n) from a task, value() here."""

    def __init__(self, actor):
        self._actor = actor

    def update(self, n):
        self._actor.add.remote(n)  # not waited for: the count is for the eye

    def value(self):
        return _ray().get(self._actor.get.remote())
