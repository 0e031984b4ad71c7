site_name: ArtiGrasp on ManiSkill 3
theme:
  name: material
nav:
  - Home: index.md
  - Quickstart: quickstart.md
  - Configuration: configuration.md
  - Architecture: architecture.md
  - References: references.md
  - Evaluation and tables: evaluation.md
  - ARCTIC and MANO: arctic_mano.md
  - GPU runs: gpu.md
  - Multi-GPU training: multi_gpu.md
  - Results: results.md
