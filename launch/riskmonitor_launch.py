"""Start riskmonitor_node with the package's config, the planner's token topics and, for a
checkpoint with a fused monitor, its geometry topics."""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

# The planner's explicit outputs, the fused monitor's optional inputs (riskmonitor_ros.fusion).
GEOMETRY = ('plan_waypoints', 'agent_trajectories', 'mode_scores', 'agent_boxes')
# A monitor that dies is started again after this many seconds (a plain float: Jazzy's launch
# compares respawn_delay with 0.0 as it is, so a launch argument there fails at the first
# respawn). docs/reliability.md measures the time from the kill to the new node's command.
RESPAWN_DELAY_S = 0.5


def generate_launch_description():
    config = os.path.join(get_package_share_directory('riskmonitor_ros'), 'config',
                          'riskmonitor.yaml')
    return LaunchDescription([
        DeclareLaunchArgument('config', default_value=config,
                              description='parameters file of riskmonitor_node'),
        DeclareLaunchArgument('plan_token_topic', default_value='/planner/plan_token'),
        DeclareLaunchArgument('motion_tokens_topic', default_value='/planner/motion_tokens'),
        *(DeclareLaunchArgument(f'{kind}_topic', default_value=f'/planner/{kind}')
          for kind in GEOMETRY),
        DeclareLaunchArgument('respawn', default_value='true',
                              description='start the node again if it dies'),
        Node(
            package='riskmonitor_ros',
            executable='riskmonitor_node',
            name='riskmonitor',
            output='screen',
            respawn=LaunchConfiguration('respawn'),
            respawn_delay=RESPAWN_DELAY_S,
            parameters=[LaunchConfiguration('config')],
            remappings=[
                ('plan_token', LaunchConfiguration('plan_token_topic')),
                ('motion_tokens', LaunchConfiguration('motion_tokens_topic')),
                *((kind, LaunchConfiguration(f'{kind}_topic')) for kind in GEOMETRY),
            ],
        ),
    ])
