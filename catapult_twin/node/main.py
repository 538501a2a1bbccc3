"""``ros2 run catapult_twin sim`` / ``python -m catapult_twin sim``: run the ``catapult`` node.

The Jazzy idiom, with the node's own signal handling: ``rclpy.init(args)`` without rclpy's
signal handlers, spin in ``try`` until SIGINT or SIGTERM (``StopSignals``) or an external
shutdown (``ExternalShutdownException``), ``finally`` stop the twin thread, close the
observers, destroy the node and ``rclpy.try_shutdown()``. rclpy's handlers would shut the
context down at the signal, before the node closes: every line logged while closing (the
launch log's "wrote ...", the end of a launch) then failed on /rosout with "Failed to publish
log message to rosout: publisher's context is invalid" on stderr. Here the context lives until
the node is gone. Either signal ends the process with status 0 and no traceback; a second one
while closing ends it at once (the default action). A bad configuration prints one line naming
key, value and range and exits with status 2. So does a node
whose name another node already has (``name_check.py``); an exception that ends the node
ends an open launch as ``crashed``, a signal as ``shutdown``.
"""

from __future__ import annotations

import gc
import sys

from ..twin.signals import StopSignals

USAGE = """usage: sim [--ros-args ...]

Start the ROS 2 node `catapult` (the catapult digital twin). Everything after --ros-args
goes to ROS, e.g.
  sim --ros-args --params-file config/catapult.params.yaml -p time_scale:=10.0 -r __node:=pad2
Interfaces: msg_docs/topics.md, services.md, parameters.md, state_machine.md.
Without ROS (the MAVLink link and the launch log only): catapult-twin sim --no-ros --help
"""

EXIT_USAGE = 2
#: Longest executor wait, s. A wait without a timeout can miss a shutdown that lands while
#: the executor rebuilds its wait set (seen once in a full test run: SIGTERM mid-launch, and
#: the main thread waited on; rclpy has such races, e.g. ros2/rclpy#968); with this bound the
#: node notices within 0.25 s, for four extra wake-ups a second (~0.1 ms of CPU each here).
SPIN_TIMEOUT = 0.25



def _executor(context):
    """The SingleThreadedExecutor: the node has no timers (its twin thread does the timing), so
    it only answers services and parameters and is idle otherwise. (rclpy 7.1.6's experimental
    EventsExecutor was measured spinning a core at 100 % here.)"""
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor(context=context)


def main(argv: list[str] | None = None) -> int:
    """Run the node until SIGINT/SIGTERM; returns the exit status."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.utilities import remove_ros_args

    args = ["sim", *(sys.argv[1:] if argv is None else argv)]
    extra = remove_ros_args(args)[1:]
    if extra:
        if extra[0] in ("-h", "--help"):
            print(USAGE, end="")
            return 0
        print(f"sim: error: unexpected arguments {' '.join(extra)} (ROS arguments go after --ros-args)", file=sys.stderr)
        return EXIT_USAGE

    from rclpy.signals import SignalHandlerOptions

    from .twin_node import CatapultNode, StartupError

    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopSignals()
    node = None
    status = 0
    crashed = False  # an exception ends the process: the launch log says "crashed", not "shutdown"
    try:
        node = CatapultNode()
        executor = _executor(rclpy.get_default_context())
        executor.add_node(node)
        # A full GC pass over the ~80,000 objects of rclpy, numpy and the plug-ins takes about
        # 20 ms here and would land inside the 1 kHz physics loop; freeze what exists at start
        # so the collector only ever walks what the launches allocate.
        gc.collect()
        gc.freeze()
        node.start()
        context = rclpy.get_default_context()
        while context.ok() and stop.requested is None and node.refusal is None:  # executor.spin() waits without a timeout: see SPIN_TIMEOUT
            executor.spin_once(timeout_sec=SPIN_TIMEOUT)
        if node.refusal is not None:  # its name was taken when it started
            raise StartupError(node.refusal)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except StartupError as exc:
        print(f"sim: error: {exc}", file=sys.stderr)
        status = EXIT_USAGE
    except Exception as exc:
        from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

        if not isinstance(exc, (InvalidParameterValueException, InvalidParameterTypeException)):
            crashed = True
            raise
        print(f"sim: error: {exc}", file=sys.stderr)
        status = EXIT_USAGE
    finally:
        if node is not None:
            node.stop()
            node.close("crashed" if crashed else "shutdown")
            node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == "__main__":
    sys.exit(main())
