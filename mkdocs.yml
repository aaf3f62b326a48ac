# The documentation site: make docs (strict: a broken link, reference or docstring fails the build).
site_name: pincal
site_description: Kinematic calibration of robot arms on Pinocchio
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  font: false  # the system's fonts: the pages fetch nothing from elsewhere
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.suggest
  palette:
    - scheme: default
      primary: indigo
exclude_docs: |
  hooks/
extra_css:
  - stylesheets/extra.css
hooks:
  - docs/hooks/cli_reference.py
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            docstring_options:
              warn_missing_types: false  # the signatures carry the types where they matter
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            show_if_no_docstring: false
            filters: ["!^_"]
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Reading the results: reading-results.md
  - Guides:
      - Your robot (URDF, xacro, names): guides/robots.md
      - Laser tracker and motion capture: guides/tracker-mocap.md
      - Cameras and hand-eye: guides/cameras.md
      - Calibration table: guides/calibration-table.md
      - Fixtures and ball bars: guides/fixtures.md
      - Theodolites: guides/theodolites.md
      - Several sessions: guides/sessions.md
      - Joint errors beyond geometry: guides/joint-errors.md
      - Planning where to measure: guides/planning.md
      - Using the calibration on the robot: guides/on-the-robot.md
      - Universal Robots: guides/universal-robots.md
      - ROS bags: guides/ros-bags.md
      - Dynamic identification: guides/dynamics.md
      - Python API: guides/python.md
  - Results on real robots: results.md
  - The method: method.md
  - Speed: speed.md
  - Limitations: limitations.md
  - Reference:
      - Command line: reference/cli.md
      - File contract: interface.md
      - Architecture: architecture.md
      - API:
          - Package: reference/api/index.md
          - model: reference/api/model.md
          - measurements: reference/api/measurements.md
          - fit: reference/api/fit.md
          - dynamics: reference/api/dynamics.md
          - use: reference/api/use.md
          - ur: reference/api/ur.md
          - campaigns: reference/api/campaigns.md
          - report: reference/api/report.md
          - io: reference/api/io.md
          - cli: reference/api/cli.md
