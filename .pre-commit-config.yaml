# pre-commit install  — then every commit runs what .ci/run checks before the tests.
# Local hooks use the tools of the test extra (pip install -e ".[test]"), so a hook and CI run one version, and
# mypy sees the installed numpy, traitlets and the package itself.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: ruff check --fix --force-exclude
        language: system
        types_or: [python, pyi, jupyter]
      - id: ruff-format
        name: ruff format
        entry: ruff format --force-exclude
        language: system
        types_or: [python, pyi, jupyter]
      - id: mypy
        name: mypy
        entry: mypy
        language: system
        pass_filenames: false
        files: ^(src/|build_js\.py|pyproject\.toml)
      - id: biome
        name: biome check (js/)
        entry: npx biome check --write --no-errors-on-unmatched --files-ignore-unknown=true
        language: system
        files: ^js/
