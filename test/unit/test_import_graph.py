"""The import graph of both packages: no cycles, and no import from a lower layer to a higher one.

Every import counts, also those inside functions and under TYPE_CHECKING: a cycle that is only
broken by importing late is still a cycle of responsibilities.
"""
import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ('riskmonitor_ros', 'riskmonitor_bench')


def module_name(path):
    parts = path.relative_to(ROOT).with_suffix('').parts
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def modules():
    return {module_name(p): p for package in PACKAGES for p in (ROOT / package).rglob('*.py')}


def resolve(name, known):
    """Return the longest known module that `name` (a dotted import target) lies in."""
    while name and name not in known:
        name = name.rpartition('.')[0]
    return name or None


def import_graph():
    """Return {module: set of project modules it imports}."""
    known = modules()
    graph = {}
    for name, path in known.items():
        targets = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                targets.update(f'{node.module}.{alias.name}' for alias in node.names)
        graph[name] = {t for t in (resolve(t, known) for t in targets)
                       if t is not None and t != name}
    return graph


def cycles(graph):
    """Return the strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def layer(module):
    """Return a module's layer: 0 vehicle library, 1 its CLI, 2 bench library, 3 bench CLI."""
    package, _, rest = module.partition('.')
    is_cli = rest == 'cli' or rest.startswith('cli.')
    return (2 if package == 'riskmonitor_bench' else 0) + is_cli


@pytest.fixture(scope='module')
def graph():
    return import_graph()


def test_the_graph_sees_the_known_imports(graph):
    # The walker itself: a top-level, a package-relative and a function-level import.
    assert 'riskmonitor_ros.bag' in graph['riskmonitor_ros.dataset']
    assert 'riskmonitor_ros.tokens' in graph['riskmonitor_ros.bag']
    assert 'riskmonitor_ros.replay' in graph['riskmonitor_ros.demo']  # imported in _play


def test_cycle_finder_finds_a_planted_cycle():
    assert cycles({'a': {'b'}, 'b': {'c'}, 'c': {'a'}, 'd': {'a'}}) == [['a', 'b', 'c']]
    assert cycles({'a': {'b'}, 'b': set()}) == []


def test_no_import_cycles(graph):
    assert cycles(graph) == []


def test_the_vehicle_package_never_imports_the_benchmark(graph):
    offending = {m: sorted(t for t in targets if t.startswith('riskmonitor_bench'))
                 for m, targets in graph.items() if m.startswith('riskmonitor_ros')}
    assert {m: t for m, t in offending.items() if t} == {}


def test_no_import_from_a_lower_layer_to_a_higher_one(graph):
    upward = sorted((m, t) for m, targets in graph.items() for t in targets
                    if layer(t) > layer(m) and not (layer(m) == 3 and layer(t) == 1))
    # The bench CLI may use the vehicle CLI's argument helpers (layer 3 -> 1 is downward).
    assert upward == []


def third_party_importers(package):
    """Return the project modules that import `package` (anywhere in the module)."""
    found = set()
    for name, path in modules().items():
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module] if isinstance(node, ast.ImportFrom) and node.module else [])
            if any(n == package or n.startswith(package + '.') for n in names):
                found.add(name)
    return found


def test_only_the_cluster_module_imports_ray():
    # Ray is the optional cluster extra: one module speaks to it, and only when asked to.
    assert third_party_importers('ray') == {'riskmonitor_ros.cluster'}
    assert third_party_importers('onnxruntime') == {'riskmonitor_ros.onnx_model'}
