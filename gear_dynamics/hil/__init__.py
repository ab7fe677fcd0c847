"""Hardware-in-the-loop logic, free of ROS: drive profiles, drive-input conditioning and the
live model that advances the engine block by block in step with a rig.

The nodes (``gear_model``, ``drive_profile``, ``rig_simulator``) and the offline tools
(``validate-bag``, tests) call the same classes, so a bag replayed offline gives what the
live node computed.
"""
