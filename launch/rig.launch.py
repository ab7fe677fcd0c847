"""ros2 launch gear_dynamics rig.launch.py [profile:=demo] [run_dir:=bags/run1]

The same graph as `gear-dynamics up --profile PROFILE` (gear_dynamics/suite/launcher.py),
for a rig PC with ROS 2 Jazzy from apt: the nodes, parameter files, overrides and timed
service calls are read from the same launch profile (config/profiles/PROFILE.yaml), so
the two launchers cannot drift apart. Start-up order is not enforced here (ros2 launch
starts every node at once): can_bridge reopens its port with backoff until the rig
simulator has created it, and every consumer waits for its inputs.
"""
import yaml
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction, TimerAction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def _substitute(value, run_dir):
    if isinstance(value, str):
        return value.replace("{run_dir}", run_dir)
    if isinstance(value, list):
        return [_substitute(v, run_dir) for v in value]
    return value


def _graph(context):
    from gear_dynamics.suite.launch_profile import config_dir, load_profile
    profile = load_profile(LaunchConfiguration("profile").perform(context))
    run_dir = LaunchConfiguration("run_dir").perform(context)
    actions = []
    for entry in profile.nodes:
        if not entry.enabled:
            continue
        parameters = []
        if entry.params_file:
            parameters.append(str(config_dir() / entry.params_file))
        if entry.params:
            parameters.append({k: _substitute(v, run_dir) for k, v in entry.params.items()})
        actions.append(Node(package="gear_dynamics", executable=entry.executable, name=entry.name,
                            parameters=parameters, output="screen"))
    for action in profile.actions:
        request = yaml.safe_dump(action.request, default_flow_style=True).strip()
        actions.append(TimerAction(period=action.at, actions=[ExecuteProcess(
            cmd=["ros2", "service", "call", action.service, action.type, request], output="screen")]))
    return actions


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("profile", default_value="demo", description="launch profile in config/profiles/"),
        DeclareLaunchArgument("run_dir", default_value="bags/rig_run", description="folder for the recorded bag"),
        OpaqueFunction(function=_graph),
    ])
