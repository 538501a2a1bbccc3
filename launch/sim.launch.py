"""Start the catapult twin with a chosen ROS params file.

    ros2 launch catapult_twin sim.launch.py
    ros2 launch catapult_twin sim.launch.py params_file:=/path/to/my.params.yaml node_name:=pad2 time_scale:=10.0

Arguments: ``params_file`` (default: the installed ``config/catapult.params.yaml``, the
paper's 50 kg case), ``node_name`` (default ``catapult``; all topics follow it),
``time_scale`` and ``use_sim_time`` (default: not given, so the params file's value holds;
given, they override it). A params file written by ``ros2 param dump`` starts the twin
again as it was, its ``time_scale`` and ``use_sim_time`` included.
"""

from pathlib import Path

from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

from launch import LaunchDescription

#: Launch arguments that override a parameter of the params file only when given: name -> type.
OVERRIDES = {"time_scale": float, "use_sim_time": bool}
#: The default of an override argument: not given (the params file's value holds).
NOT_GIVEN = ""


def _default_params_file() -> str:
    try:
        from ament_index_python.packages import get_package_share_directory

        return str(Path(get_package_share_directory("catapult_twin")) / "config" / "catapult.params.yaml")
    except Exception:  # source tree without an install: the file next to this one
        return str(Path(__file__).resolve().parents[1] / "config" / "catapult.params.yaml")


def given_overrides(values: dict[str, str]) -> dict[str, type]:
    """The override arguments that were given (not empty): name -> parameter type."""
    return {name: kind for name, kind in OVERRIDES.items() if values.get(name, NOT_GIVEN).strip() != NOT_GIVEN}


def _twin(context):
    """The node, with the params file first and after it only the arguments that were given
    (a later entry wins in ROS, so an argument left out must not be passed at all)."""
    given = given_overrides({name: LaunchConfiguration(name).perform(context) for name in OVERRIDES})
    parameters = [LaunchConfiguration("params_file")]
    if given:
        # launch_ros converts (and checks) a substitution's text to the type; a plain str it would refuse
        parameters.append({name: ParameterValue(LaunchConfiguration(name), value_type=kind) for name, kind in given.items()})
    return [
        Node(
            package="catapult_twin",
            executable="sim",
            name=LaunchConfiguration("node_name"),
            output="screen",
            emulate_tty=True,
            parameters=parameters,
        )
    ]


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription(
        [
            DeclareLaunchArgument("params_file", default_value=_default_params_file(), description="ROS params YAML of the twin"),
            DeclareLaunchArgument("node_name", default_value="catapult", description="node name (topics: /<node_name>/...)"),
            DeclareLaunchArgument(
                "time_scale", default_value=NOT_GIVEN, description="node seconds per wall second (default: the params file's)"
            ),
            DeclareLaunchArgument(
                "use_sim_time", default_value=NOT_GIVEN, description="follow /clock, time_scale must be 1.0 (default: the params file's)"
            ),
            OpaqueFunction(function=_twin),
        ]
    )
