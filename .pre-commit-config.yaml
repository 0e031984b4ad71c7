# pre-commit hooks: `.venv/bin/pre-commit install` once, then they run on the files of each commit.
# The same checks as `make lint` (rules and versions from pyproject.toml). mypy runs the project's
# own interpreter (language: system), so activate the venv (or put .venv/bin on PATH) to commit.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        language: python
        additional_dependencies: ["ruff==0.17.7"]
        entry: ruff check --fix
        types_or: [python, pyi]
        require_serial: true
      - id: ruff-format
        name: ruff format
        language: python
        additional_dependencies: ["ruff==0.17.7"]
        entry: ruff format
        types_or: [python, pyi]
        require_serial: true
      - id: mypy
        name: mypy (src/mdp, src/eval)
        language: system
        entry: python -m mypy
        files: ^src/(mdp|eval)/
        types: [python]
        pass_filenames: false
