"""The robot and its chain, as pincal models it: the bottom stage every other one builds on.

- ``robot``: a Pinocchio model loaded from a URDF or an example-robot-data name, and the chain to the tool.
- ``catalogue``: robots pincal ships beyond example-robot-data, and their default tool frames.
- ``joint_links``: how each chain joint's placement is written (DH, Hayati, coaxial), exact at nominal.
- ``parametrisation``: the parameter vector (joints, base, tool, planes, points, joint errors) and its blocks.
- ``joint_errors``, ``joint_correction``: configuration-dependent joint errors (harmonics, gravity compliance).
- ``kinematics``: the chain at many configurations at once; ``twists``: the analytic Jacobian's columns.
- ``collision``: self-collision checks; ``reach``: inverse kinematics to a place.
- ``native_stderr``: what C++ libraries print, silenced and kept for the error message.

Imports only :mod:`pincal.io` and the package-wide modules.
"""
