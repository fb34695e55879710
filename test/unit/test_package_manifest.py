"""package.xml lists exactly what the vehicle package imports at run time, and nothing else."""
import ast
from pathlib import Path
import sys
import xml.etree.ElementTree as ET

ROOT = Path(__file__).resolve().parents[2]
# Python packages by their rosdep keys; the others come from pip (package.xml says which).
ROSDEP_PYTHON = {'numpy': 'python3-numpy', 'yaml': 'python3-yaml', 'tqdm': 'python3-tqdm',
                 'matplotlib': 'python3-matplotlib'}
PIP_ONLY = {'torch', 'mcap', 'mcap_ros2', 'safetensors',
            'onnx', 'onnxruntime', 'onnxscript',  # optional: the onnx extra
            'ray',  # optional: the cluster extra
            'foxglove'}  # optional: the viz extra
# Imported by a dependency rather than by our code: mcap reads zstd chunks through zstandard.
INDIRECT = {'python3-zstandard'}


def runtime_imports():
    """Return the top-level names that riskmonitor_ros and its launch files import."""
    files = [*(ROOT / 'riskmonitor_ros').rglob('*.py'), *(ROOT / 'launch').glob('*.py')]
    names = set()
    for path in files:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names.update(alias.name.split('.')[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names.add(node.module.split('.')[0])
    return {n for n in names if n not in sys.stdlib_module_names and n != 'riskmonitor_ros'}


def test_exec_depends_are_the_runtime_imports():
    root = ET.parse(ROOT / 'package.xml').getroot()
    declared = {e.text for e in root.findall('exec_depend')}
    imports = runtime_imports()
    expected = {ROSDEP_PYTHON.get(n, n) for n in imports - PIP_ONLY} | INDIRECT
    assert declared == expected
    assert 'python3-scipy' not in declared  # the benchmark world's, not the vehicle's
