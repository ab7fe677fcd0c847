"""ROS 2 adapters: one file a node, each a thin layer over library calls.

A node file reads top to bottom (parameters, publishers/subscriptions, callbacks,
``main()``) and holds no physics and no math: those live in ``model/`` and
``analysis/``. Shared node plumbing: ``parameters`` (declared with descriptor,
range and unit), ``diagnostics`` (``/diagnostics`` at 1 Hz), ``runner`` (a
``main()`` that spins one node and shuts down cleanly on SIGINT/SIGTERM).
"""
