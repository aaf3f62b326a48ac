"""File formats, and nothing of robots or fits: the stage every other one may use.

- ``urdf_text``, ``urdf_document``, ``urdf_export``: a URDF read once, checked, and edited losslessly;
  ``xacro_file``: a xacro description expanded to URDF (the xacro package, no ROS).
- ``measurements_csv``, ``csv_checks``, ``csv_write``: measurement tables; ``units``: mm and degrees.
- ``bags``, ``bag_writer``, ``recordings``: ROS bags as time series; ``bag_images``: camera images in bags.
- ``boards``, ``board_detection``, ``images``: calibration boards, OpenCV's detection of them, image files.
- ``safe_yaml``, ``strict_json``: YAML and JSON without surprises.
- ``files``, ``outputs``: outputs written whole or not at all, as one transaction.
- ``shipped_data``: the real data sets installed with the package (``pincal.data``).
"""
