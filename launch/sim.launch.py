"""Start the catapult twin with a chosen ROS params file.

    ros2 launch catapult_twin sim.launch.py
    ros2 launch catapult_twin sim.launch.py params_file:=/path/to/my.params.yaml node_name:=pad2 time_scale:=10.0

Arguments: ``params_file`` (default: the installed ``config/catapult.params.yaml``, the
paper's 50 kg case), ``node_name`` (default ``catapult``; all topics follow it),
``time_scale`` (default 1.0), ``use_sim_time`` (default false).
"""

from pathlib import Path

from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

from launch import LaunchDescription


def _default_params_file() -> str:
    try:
        from ament_index_python.packages import get_package_share_directory

        return str(Path(get_package_share_directory("catapult_twin")) / "config" / "catapult.params.yaml")
    except Exception:  # source tree without an install: the file next to this one
        return str(Path(__file__).resolve().parents[1] / "config" / "catapult.params.yaml")


def generate_launch_description() -> LaunchDescription:
    params_file = LaunchConfiguration("params_file")
    return LaunchDescription(
        [
            DeclareLaunchArgument("params_file", default_value=_default_params_file(), description="ROS params YAML of the twin"),
            DeclareLaunchArgument("node_name", default_value="catapult", description="node name (topics: /<node_name>/...)"),
            DeclareLaunchArgument("time_scale", default_value="1.0", description="node seconds per wall second"),
            DeclareLaunchArgument("use_sim_time", default_value="false", description="follow /clock (time_scale must be 1.0)"),
            Node(
                package="catapult_twin",
                executable="sim",
                name=LaunchConfiguration("node_name"),
                output="screen",
                emulate_tty=True,
                parameters=[
                    params_file,
                    {
                        "time_scale": ParameterValue(LaunchConfiguration("time_scale"), value_type=float),
                        "use_sim_time": ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool),
                    },
                ],
            ),
        ]
    )
