# The documentation site: the Sphinx build of docs/ that CI runs (tests/test_docs.py:
# python -m sphinx -W --keep-going -b html docs ...), warnings as errors, with probskin
# installed from this checkout with its docs extra (pyproject.toml).
version: 2

build:
  os: ubuntu-22.04
  tools:
    python: "3.12"

sphinx:
  configuration: docs/conf.py
  builder: html
  fail_on_warning: true

python:
  install:
    - method: pip
      path: .
      extra_requirements:
        - docs
