from glob import glob
import os

from setuptools import find_packages, setup

PACKAGE = 'riskmonitor_ros'
# motmetrics: the CLEAR MOT counts of the nuScenes tracking protocol (sim/perception_stats.py)
SIM = ['highway-env==1.12.1', 'gymnasium==1.4.0', 'scipy>=1.9', 'motmetrics==1.4.0']
ONNX = ['onnx>=1.16', 'onnxruntime>=1.18', 'onnxscript>=0.2']
CLUSTER = ['ray>=2.40']
VIZ = ['foxglove-sdk>=0.30']


def tree(directory):
    """Return data_files entries that install `directory` with its layout under share/."""
    entries = []
    for root, _, files in os.walk(directory):
        if files:
            entries.append((os.path.join('share', PACKAGE, root),
                            [os.path.join(root, f) for f in sorted(files)]))
    return entries


setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={PACKAGE: ['data/*.safetensors', 'msg_schemas/*.msg'],
                  'riskmonitor_bench': ['data/*.safetensors']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/launch', glob('launch/*_launch.py')),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
        ('share/' + PACKAGE + '/msg_schemas', glob('msg_schemas/*.msg')),
    ] + tree('bags'),
    python_requires='>=3.10',
    # torch is deliberately absent: a bare `torch` requirement pulls a multi-GB CUDA build on a
    # machine without torch. Install the CPU build first (the `cpu` extra, or the Makefile).
    install_requires=[
        'numpy>=1.24',
        'mcap>=1.2',
        'mcap-ros2-support>=0.5',
        'safetensors>=0.4',
        'zstandard>=0.21',
        'tqdm>=4.60',
        'matplotlib>=3.6',
        'PyYAML>=6.0',
    ],
    extras_require={
        'cpu': ['torch==2.13.0'],
        # The benchmark world (`riskmonitor sim`, `riskmonitor bench paper`): the simulator,
        # and scipy for the paper's test-set balancing (an integer program, scipy's milp).
        # Apart so that the monitor and its demo install in half the pip time.
        'sim': SIM,
        # ROS 2 Jazzy from the package registry, for machines with no ROS install. A colcon
        # workspace takes rclpy and the messages from the ROS install instead.
        'ros': [
            'ros-jazzy-rclpy',
            'ros-jazzy-common-interfaces',
            'ros-jazzy-rmw-fastrtps-cpp',
        ],
        # ONNX export (`riskmonitor export`) and the node's and score's onnxruntime backend.
        'onnx': ONNX,
        # `score --ray` and `sim generate --ray`: work as tasks on a Ray cluster (docs/scale.md).
        'cluster': CLUSTER,
        # `riskmonitor watch --foxglove`: the live topics and the scene in the Foxglove app.
        'viz': VIZ,
        # Without the cluster extra (Ray, 250 MB): its tests are `slow`, `make test-all` adds it.
        'test': SIM + ONNX + VIZ + [
            'websockets>=12',  # the Foxglove server's test client
            'hypothesis>=6.100',  # the fuzz properties (test/unit/test_fuzz.py)
            'pytest>=7', 'pytest-xdist>=3.5', 'scikit-learn>=1.3', 'flake8>=6', 'rosbags>=0.11',
            # colcon, to build the package in a workspace as a ROS 2 user would
            'colcon-core', 'colcon-python-setup-py', 'colcon-ros', 'colcon-package-information',
            'colcon-package-selection', 'colcon-parallel-executor', 'colcon-output',
        ],
    },
    zip_safe=True,
    maintainer='riskmonitor_ros maintainers',
    maintainer_email='maintainers@users.noreply.github.com',
    description='Collision-risk monitor for end-to-end driving planners (RiskMonitor) on ROS 2',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'riskmonitor = riskmonitor_ros.cli.main:main',
            'riskmonitor_node = riskmonitor_ros.node:main',
            'riskmonitor_lifecycle_node = riskmonitor_ros.lifecycle_node:main',
            # The benchmark world as a live planner (`riskmonitor sim drive`), for launch files.
            'riskmonitor_sim_planner = riskmonitor_bench.cli.sim:drive_main',
        ],
        # The benchmark world's verbs of the `riskmonitor` command (riskmonitor_ros.cli.main).
        'riskmonitor.verbs': [
            'sim = riskmonitor_bench.cli.sim',
            'bench = riskmonitor_bench.cli.bench',
        ],
    },
)
