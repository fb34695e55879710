"""The package as ROS 2 sees it: package.xml, and a colcon build of a workspace holding it."""
import os
from pathlib import Path
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

ROOT = Path(__file__).resolve().parents[2]


def test_package_xml_is_format_3_ament_python_with_the_ros_dependencies():
    root = ET.parse(ROOT / 'package.xml').getroot()
    assert root.get('format') == '3' and root.findtext('name') == 'riskmonitor_ros'
    assert root.find('export/build_type').text == 'ament_python'
    depends = {e.text for e in root.findall('exec_depend')}
    assert {'rclpy', 'std_msgs', 'sensor_msgs', 'diagnostic_msgs', 'std_srvs'} <= depends


def _tracked_files():
    out = subprocess.run(['git', 'ls-files'], cwd=ROOT, capture_output=True, text=True)
    if out.returncode != 0:
        pytest.skip('not a git checkout')
    return out.stdout.split()


def test_colcon_build_installs_scripts_data_and_module(tmp_path):
    src = tmp_path / 'src' / 'riskmonitor_ros'
    for name in _tracked_files():
        target = src / name
        target.parent.mkdir(parents=True, exist_ok=True)
        if (ROOT / name).is_symlink():
            target.symlink_to(os.readlink(ROOT / name))
        elif (ROOT / name).is_file():
            shutil.copy2(ROOT / name, target)
    env = {**os.environ, 'AMENT_PREFIX_PATH': sys.prefix}
    colcon = shutil.which('colcon', path=os.path.dirname(sys.executable)) or 'colcon'
    subprocess.run([colcon, 'build', '--packages-select', 'riskmonitor_ros'], cwd=tmp_path,
                   env=env, check=True, capture_output=True)
    prefix = tmp_path / 'install' / 'riskmonitor_ros'
    assert (prefix / 'lib' / 'riskmonitor_ros' / 'riskmonitor').is_file()
    share = prefix / 'share' / 'riskmonitor_ros'
    assert (share / 'package.xml').is_file()
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages'
            / 'riskmonitor_ros').is_file()
    assert (share / 'msg_schemas' / 'sensor_msgs__msg__Image.msg').is_file()
    assert (share / 'bags' / 'sample_train' / 'metadata.yaml').is_file()
    site = next(prefix.glob('lib/python3*/site-packages'))
    # The installed module (not this checkout) is what the installed command imports.
    probe = subprocess.run(
        [sys.executable, '-c', 'import riskmonitor_ros.bag as b; print(b.__file__); '
         'print(b.load_schema("sensor_msgs/msg/Image").splitlines()[0])'],
        env={**env, 'PYTHONPATH': str(site)}, cwd=tmp_path, capture_output=True, text=True,
        check=True).stdout.splitlines()
    assert probe[0].startswith(str(site))
    assert probe[1].strip()
    subprocess.run([str(prefix / 'lib' / 'riskmonitor_ros' / 'riskmonitor'), 'eval', '--help'],
                   env={**env, 'PYTHONPATH': str(site)}, check=True, capture_output=True)
