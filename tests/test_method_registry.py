"""The methods' registry: one spec per method, and every list of the methods is the registry's."""

from __future__ import annotations

import subprocess
import sys
from typing import get_args

from aerocomm_cli.io.schemas import METHOD_NAMES
from aerocomm_cli.methods import METHODS, SPECS
from aerocomm_cli.scenario import SolverOptions
from conftest import ROOT


def test_the_scenario_schema_offers_auto_and_every_registered_method_in_its_order():
    field = SolverOptions.model_fields["method"]
    assert get_args(field.annotation) == ("auto", *SPECS)
    assert f"auto: the first that applies ({', '.join(SPECS)})" in field.description
    assert METHOD_NAMES == tuple(SPECS)


def test_every_spec_is_its_module_s_method_and_falls_back_to_a_later_one():
    order = list(SPECS)
    assert list(METHODS) == order
    for name, spec in SPECS.items():
        assert spec.name == name and METHODS[name].NAME == name
        assert spec.module == f"aerocomm_cli.methods.{name}"
        assert spec.certifies in ("always", "may", "fixed speeds")
        assert spec.fallback is None or order.index(spec.fallback) > order.index(name)


def test_the_registry_and_the_pipeline_load_no_solver_library():
    code = ("import sys\nimport aerocomm_cli.pipeline, aerocomm_cli.verification.grid_error\n"
            "print(sorted(m for m in ('casadi', 'scipy') if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert done.stdout.strip() == "[]"
