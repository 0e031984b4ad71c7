site_name: ArtiGrasp on ManiSkill 3
site_description: Physically simulated bi-manual dexterous grasping and articulation on SAPIEN 3 / ManiSkill 3
theme:
  name: material
  font: false                # system fonts: the site loads nothing from other hosts (works offline)
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - attr_list                # {#id} on the configuration reference's headings
  - admonition
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:       # --8<-- "docs/data/<table>/table.md": generated tables, sweeps/README.md
      base_path: ["."]
      check_paths: true
# The 3D viewer's script (web/viewer/, three.js from the npm registry) bundled into the site as viewer/viewer.js.
hooks:
  - web/viewer/mkdocs_hook.py
# Generated snippets are included into pages, not pages of their own.
exclude_docs: |
  data/**/*.md
nav:
  - Home: index.md
  - Quickstart: quickstart.md
  - Concepts:
      - The hand: concepts/hand.md
      - Objects: concepts/objects.md
      - References: concepts/references.md
      - The shipped references: references.md
      - Features: concepts/features.md
      - Rewards: concepts/rewards.md
      - Curriculum: concepts/curriculum.md
      - Tasks: concepts/tasks.md
  - Reproduce the tables:
      - Table I: reproduce/table1.md
      - Table II: reproduce/table2.md
      - Table IV: reproduce/table4.md
      - Table V: reproduce/table5.md
      - Sweeps: sweeps.md
  - Pictures and videos: pictures.md
  - 3D viewer:
      - The viewer: viewer/index.md
      - A PD+IK articulation trial: viewer/articulate.md
      - The composed sequence: viewer/sequence.md
  - Configuration:
      - Guide: configuration.md
      - Reference: reference/configuration.md
  - Architecture: architecture.md
  - Evaluation and tables: evaluation.md
  - Differences from the paper's code: differences.md
  - ARCTIC and MANO: arctic_mano.md
  - GPU runs: gpu.md
  - Multi-GPU training: multi_gpu.md
  - Results: results.md
