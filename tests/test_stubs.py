"""The .pyi stubs and the compiled module must agree: a test that fails when they drift."""

import ast
import inspect
from pathlib import Path

from scppl import _native

STUB = Path(__file__).resolve().parents[1] / "python" / "scppl" / "_native.pyi"


def _stub_names() -> dict[str, set[str]]:
    tree = ast.parse(STUB.read_text())
    names: dict[str, set[str]] = {"": set()}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            names[node.name] = {
                n.name
                for n in node.body
                if isinstance(n, ast.FunctionDef) and not n.name.startswith("__")
            }
            names[""].add(node.name)
        elif isinstance(node, ast.FunctionDef):
            names[""].add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names[""].add(node.target.id)
    return names


def _runtime_names() -> dict[str, set[str]]:
    names: dict[str, set[str]] = {"": set()}
    for name, obj in vars(_native).items():
        if name.startswith("_") and name != "__version__":
            continue
        names[""].add(name)
        if inspect.isclass(obj):
            names[name] = {m for m in vars(obj) if not m.startswith("__")}
    return names


def test_stub_module_level_names_match_the_compiled_module():
    assert _stub_names()[""] == _runtime_names()[""]


def test_stub_class_members_match_the_compiled_module():
    stub, runtime = _stub_names(), _runtime_names()
    for cls in stub[""]:
        if cls in stub:
            assert stub[cls] == runtime[cls], cls
