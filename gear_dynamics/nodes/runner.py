"""``main()`` for a node executable: init, build the node, spin, shut down cleanly.

SIGINT and SIGTERM (rclpy's default signal handlers) end the spin; the node's
``close()`` (if any) then runs, so files are closed and buses released. A bad
parameter (ConfigError) prints one line and exits 2, as the CLI does.
"""
from __future__ import annotations

import sys

EXIT_CONFIG = 2


def run_node(factory, args=None, executor_threads: int = 1) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor

    from gear_dynamics.errors import ConfigError
    rclpy.init(args=args if args is not None else sys.argv)
    node = None
    try:
        try:
            node = factory()
        except ConfigError as err:
            print(f"error: {err}", file=sys.stderr)
            return EXIT_CONFIG
        executor = SingleThreadedExecutor() if executor_threads == 1 else MultiThreadedExecutor(executor_threads)
        executor.add_node(node)
        node.get_logger().info("ready")
        try:
            executor.spin()
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        return 0
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
