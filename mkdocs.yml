site_name: gimbalkit
site_description: Quaternion orientation pipeline for real IMU and pan-tilt servo hardware, with a simulated twin of every device
docs_dir: docs
site_dir: site
strict: true

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

exclude_docs: |
  hooks/

hooks:
  - docs/hooks/sphinx_roles.py

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

markdown_extensions:
  - admonition
  - attr_list
  - def_list
  - footnotes
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences
  - pymdownx.snippets:
      # README sections, firmware_bridge/PROTOCOL.md and examples/rig.toml are included
      # from their one place in the repository, not copied
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src, sim]
          options:
            docstring_style: numpy
            docstring_options:
              # drivers document the keywords they pass on through **kw to their base
              warn_unknown_params: false
            docstring_section_style: table
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: false
            members_order: source
            filters: ["!^_"]
            show_submodules: false
            heading_level: 2
            merge_init_into_class: true
            show_if_no_docstring: false

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Conventions: conventions.md
  - Guides:
      - Quaternions: guides/quaternions.md
      - Filters and accuracy: guides/filters.md
      - Devices: guides/devices.md
      - Simulators: guides/simulators.md
      - Test with gimbalsim: guides/testing-with-gimbalsim.md
      - Drive a rig: guides/rig.md
      - Manual control: guides/manual.md
      - Stabilization figures: guides/stabilization.md
      - Calibrate the sensors: guides/calibration.md
      - ROS 2: guides/ros2.md
      - Live view (Foxglove): guides/view.md
      - Firmware: guides/firmware.md
      - Firmware wire protocol: guides/protocol.md
      - Performance: guides/performance.md
      - Reliability: guides/reliability.md
  - API reference:
      - Overview: api/index.md
      - gimbalkit.quat: api/quat.md
      - gimbalkit.filters: api/filters.md
      - gimbalkit.errors: api/errors.md
      - gimbalkit.config: api/config.md
      - gimbalkit.backend: api/backend.md
      - gimbalkit.control: api/control.md
      - gimbalkit.logs: api/logs.md
      - gimbalkit.ros2: api/ros2.md
      - gimbalkit.view: api/view.md
      - gimbalkit.calibration: api/calibration.md
      - gimbalkit.accuracy: api/accuracy.md
      - Devices: api/devices.md
      - gimbalsim: api/gimbalsim.md
