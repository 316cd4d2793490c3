site_name: texval
site_description: Real-time texture-mapping techniques (shadow maps, reflection maps, light, opacity and specular maps) graded against Mitsuba 3 ground truth
docs_dir: docs
strict: true
exclude_docs: |
  layers_svg.py
validation:
  links:
    anchors: warn
    unrecognized_links: warn

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
    - search.highlight

nav:
  - Home: index.md
  - Quick start: quickstart.md
  - Commands: commands.md
  - Reports and the image viewer: reports.md
  - Contracts:
      - Scene format: scene-format.md
      - Results contract: results-contract.md
  - Design: design.md
  - Techniques:
      - Shadow maps: techniques/shadow-maps.md
      - Shadow techniques engines ship: techniques/engine-shadows.md
      - Area-light shadows: techniques/area-shadows.md
      - Reflection maps: techniques/reflection-maps.md
      - Radiance techniques: techniques/radiance.md
      - Specular maps: techniques/specular-maps.md
      - Opacity maps: techniques/opacity-maps.md
      - Light maps: techniques/light-maps.md
      - Image-based lighting: techniques/ibl.md
  - Backends:
      - The engines table: engines.md
      - pyrender: backends/pyrender.md
      - three.js: backends/threejs.md
      - Babylon.js: backends/babylon.md
  - Your own renderer: own-renderer.md
  - Sweeps and caches: sweeps.md
  - Degenerate inputs: degenerate-inputs.md
  - Measurements: measurements.md
  - API reference:
      - api/index.md
      - Scenes: api/scenes.md
      - Shadow metrics: api/shadow-metrics.md
      - Image metrics: api/image-metrics.md
      - Noise-aware comparison: api/noise.md
      - Techniques: api/techniques.md
      - Results and conventions: api/results.md

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - mdx_truly_sane_lists:
      nested_indent: 2
      truly_sane: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            heading_level: 2
