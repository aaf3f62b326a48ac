"""What a run tells its user: the JSON report, the terminal summary, the HTML page and its figures.

- ``document``, ``campaign_sections``, ``observations``: the calibration report's sections.
- ``summary``: the terminal summary and the warnings.
- ``html_page``, ``html_parts``, ``figures``, ``figure_style``, ``figures_fit``, ``figures_residuals``,
  ``figures_joint_errors``: the self-contained HTML page.
- ``parameters``: parameter, offset and joint-correction files.
- ``accuracy``, ``compensation``, ``dh_table``: the reports of ``validate``, ``compensate`` and ``dh``.
"""
