"""Active damping of gear meshes: the time-delay feedback law sample by sample
(``delay_feedback``) and the predicted stability of the delayed loop (``delay_stability``).

Plain numpy/scipy, no ROS: the delay_controller node calls these, tests call them directly.
"""
