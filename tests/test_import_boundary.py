from pathlib import Path

import yodo
from yodo.boundary import forbidden_imports, scan


def test_policy_side_never_imports_the_simulator():
    assert scan(Path(yodo.__file__).parent) == []


def test_checker_catches_every_import_form():
    assert forbidden_imports("import yodo.sim.camera\n", "yodo.policy.catbc")
    assert forbidden_imports("from yodo.sim import physics\n", "yodo.policy.catbc")
    assert forbidden_imports("from ..sim.actors import build_actor\n", "yodo.policy.catbc")
    assert forbidden_imports("from .. import sim\n", "yodo.perception.tracker")
    assert not forbidden_imports("from yodo.geometry import polygon\nimport numpy\n", "yodo.policy.catbc")
    assert not forbidden_imports("from ..geometry import solid\n", "yodo.perception.tracker")
