"""The calibrated robot on its controller: what a calibration is used for, apart from how it was fitted.

- ``calibrated``: the calibrated chain with its joint correction and the nominal one beside it.
- ``calibration_file``: the calibration as the report's ``model`` section (read and written).
- ``pose_solver``, ``compensation``: commands that put the tool where the nominal model said.
- ``targets``: target tables in, command tables out.
- ``dh``: the calibrated geometry as a DH table; ``accuracy``: ISO 9283 figures on a validation file.

Imports only the model and io.
"""
