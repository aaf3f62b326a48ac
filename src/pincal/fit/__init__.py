"""Fitting: the calibration problem, its solver and what the result can be trusted for.

- ``problem``, ``prior``, ``robust``, ``solver``: residual blocks over the parameters, Gauss-Newton / LM.
- ``sessions``, ``gauge``, ``noise_level``: several instrument placements, what no data sees, the noise.
- ``registration``, ``start``, ``start_directions``: the closed-form start (Kabsch, PnP, triangulation).
- ``calibration``: the staged fit (:func:`calibrate`); ``result``: its outcome.
- ``identifiability``, ``weak_directions``, ``uncertainty``: what the data identifies and how well.
- ``validation``, ``fold_refit``, ``model_selection``, ``pose_weighting``: held-out errors and the choices
  they decide (the joint error model and its prior width, the orientation weight); ``verdict``: whether a
  result may be used.
- ``geometry_alone``: the geometry a user loads alone (the URDF), judged as loaded back;
  ``session_registration``: a calibration placed on another session's rows (``validate --register``).

Imports the measurement models, the calibrated robot (:mod:`pincal.use`), the model and io.
"""
