"""The one hard boundary: perception and policy code never read simulator ground truth.

They get an Observation (images, joint states, calibration) and the training/receptacle CAD
models; ``yodo.sim`` owns ground truth. This module names the policy-side packages and finds any
import of ``yodo.sim`` in them; tests/test_import_boundary.py runs it over the tree.
"""

from __future__ import annotations

import ast
from pathlib import Path

POLICY_SIDE = ("perception", "policy", "nunocs", "demo", "planning", "robot", "baselines")
FORBIDDEN = "yodo.sim"


def forbidden_imports(source: str, module: str) -> list[str]:
    """Imports of yodo.sim (absolute or relative) in one module's source."""
    package = module.rsplit(".", 1)[0]
    hits = []
    for node in ast.walk(ast.parse(source)):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
            names = [base] + [f"{base}.{a.name}" for a in node.names]
        hits += [f"{module}:{node.lineno} imports {n}" for n in names
                 if n == FORBIDDEN or n.startswith(FORBIDDEN + ".")]
    return sorted(set(hits))


def scan(package_root: Path) -> list[str]:
    hits = []
    for side in POLICY_SIDE:
        for f in sorted((package_root / side).rglob("*.py")):
            module = "yodo." + ".".join(f.relative_to(package_root).with_suffix("").parts)
            hits += forbidden_imports(f.read_text(), module)
    return hits
