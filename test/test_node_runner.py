"""nodes/runner.py: what a node's main() does around the spin that a user relies on."""
import threading
import time


def test_an_error_during_a_stop_signal_counts_as_the_stop_not_a_fault():
    """rclpy shuts the context down from its signal thread, which can come just after a callback
    failed because of it: the runner waits a moment for that before it calls the error a fault."""
    import rclpy
    from rclpy.context import Context

    from gear_dynamics.nodes.runner import _stopping
    ctx = Context()
    rclpy.init(context=ctx)

    class Proxy:                       # rclpy.ok() of this test's own context
        @staticmethod
        def ok():
            return ctx.ok()
    t = time.monotonic()
    assert not _stopping(Proxy, wait_s=0.1)              # no stop: the error is a fault, after the wait
    assert time.monotonic() - t >= 0.1
    threading.Timer(0.05, ctx.shutdown).start()          # the stop lands a moment after the error
    assert _stopping(Proxy, wait_s=0.5)
    assert _stopping(Proxy, wait_s=0.0)                  # already stopped: at once


def test_the_heap_is_frozen_once_the_node_is_built():
    import gc

    from gear_dynamics.nodes.runner import freeze_heap
    before = gc.get_freeze_count()
    try:
        freeze_heap()
        assert gc.get_freeze_count() > before             # what was alive is out of the collector's walk
    finally:
        gc.unfreeze()
