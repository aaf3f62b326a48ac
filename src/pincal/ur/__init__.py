"""Universal Robots: their calibration files and ur_description's layout.

- ``model``: UR arms as their calibrations describe them (segments, DH values, angle conventions).
- ``files``: ur_calibration's kinematics YAML and a controller's calibration.conf.
- ``dh``: UR's DH chain with calibration.conf deltas; ``calibration``: applying them to a URDF.

Imports only the model and io.
"""
