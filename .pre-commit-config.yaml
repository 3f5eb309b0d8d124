# The same checks as CI (tests/test_habits.py runs them through `python3 tasks.py test`).
# Local hooks that use the project's own environment: no download, and the exact pinned versions.
# Set up once, from an activated .venv (python3 tasks.py test creates it):
#   pre-commit install
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: python -m ruff check --force-exclude
        language: system
        types_or: [python, pyi]
        require_serial: true
      - id: mypy
        name: mypy (the package, as configured in pyproject.toml)
        entry: python -m mypy
        language: system
        # mypy checks the whole package (its [tool.mypy] files), not the changed files alone
        pass_filenames: false
        types_or: [python, pyi]
        require_serial: true
