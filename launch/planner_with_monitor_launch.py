"""The benchmark world as a live planner beside riskmonitor_node: the quick start's second
example as a launch file. The node comes from riskmonitor_launch.py (the package's config, the
planner's topics); the planner is `riskmonitor sim drive` as the riskmonitor_sim_planner
executable, which publishes its tokens through riskmonitor_ros.planner_tap and obeys the
node's ~/brake. Without `ros2 launch`: `riskmonitor sim drive --with-monitor` starts the pair."""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    share = get_package_share_directory('riskmonitor_ros')
    return LaunchDescription([
        DeclareLaunchArgument('runs', default_value='3', description='scenes to drive'),
        DeclareLaunchArgument('set', default_value='critical',
                              description='scenario set: nominal, critical, frontal, side, '
                                          'stationary'),
        DeclareLaunchArgument('rate', default_value='1.0',
                              description='simulated seconds per wall-clock second'),
        IncludeLaunchDescription(PythonLaunchDescriptionSource(
            os.path.join(share, 'launch', 'riskmonitor_launch.py'))),
        Node(
            package='riskmonitor_ros',
            executable='riskmonitor_sim_planner',
            name='sim_planner',
            output='screen',
            arguments=['--runs', LaunchConfiguration('runs'), '--set', LaunchConfiguration('set'),
                       '--rate', LaunchConfiguration('rate'), '--show'],
        ),
    ])
