"""Modules used without ROS import no ROS package at module level."""
import ast
import inspect

import pytest

from riskmonitor_ros import bag, tokens


@pytest.mark.parametrize('module', [bag, tokens])
def test_no_ros_import_at_module_level(module):
    tree = ast.parse(inspect.getsource(module))
    top = [n for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))]
    names = [a.name for n in top for a in n.names] + [n.module for n in top
                                                      if isinstance(n, ast.ImportFrom)]
    assert not any(str(name).split('.')[0] in ('rclpy', 'sensor_msgs', 'std_msgs')
                   for name in names)
