"""The example scenarios, installed as the package ``aerocomm_cli.examples_data``.

pyproject.toml maps that package to this folder, so each file exists once: here in the
repository, and in the package after ``pip install``. ``aerocomm examples`` lists them and
``aerocomm examples copy NAME`` copies one out (see :mod:`aerocomm_cli.io.examples`).
"""
