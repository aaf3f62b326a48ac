"""Campaigns: measurements simulated, planned before measuring, or recorded and cut into rows.

- ``simulate``: perturbed truths and tracker campaigns; ``kinds``: sessions, fixtures, ball bars, frames;
  ``theodolites``, ``cameras``: angle and image campaigns.
- ``planning``, ``fixture_plan``: configurations chosen to identify best; ``analysis``: what a campaign
  can identify, before any data.
- ``still_phases``, ``bag_import``, ``simulate_recording``: recordings (ROS bags) to measurement rows.
- ``campaign_csv``: any campaign written as the CSV that calibrate reads.
"""
