"""The package's layering (docs/architecture.md): no module imports one above it.

The import graph is read from the sources with :mod:`ast` — every ``import`` and
``from … import`` statement, at module level or inside functions, classes and
``if TYPE_CHECKING:`` blocks alike — without importing anything. An import of
``scppl.a.b`` also runs ``scppl/__init__.py`` and ``scppl/a/__init__.py``, so those
count as imported too, and the checks follow the graph transitively: ``env`` importing
``routes`` that imported ``evaluate`` would be caught in ``env``.

Lower layers, bottom up: the environment (``env``, ``vector``, ``routes`` with its
``blocking`` criterion and ``walls``, ``config``), then ``episode`` (the one episode loop),
then the expert and the learners, then ``rollout`` (agents, episodes), then ``evaluate``
and ``viz`` side by side, then the job runner (``jobs``), then the study layer
(``scppl.studies``, floors of its own: :data:`STUDY_FLOORS`), then ``reproduce`` and the CLI.
"""

from __future__ import annotations

import ast
from collections import deque
from functools import cache
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "python"
PACKAGE = "scppl"

ENVIRONMENT = [
    "scppl.env",
    "scppl.routes",
    "scppl.blocking",
    "scppl.walls",
    "scppl.route_cache",
    "scppl.vector",
    "scppl.config",
]
ABOVE_ENVIRONMENT = [
    "scppl.episode",
    "scppl.expert",
    "scppl.algorithms",
    "scppl.train_config",
    "scppl.collection",
    "scppl.train",
    "scppl.rollout",
    "scppl.evaluate",
    "scppl.viz",
    "scppl.jobs",
    "scppl.studies",
    "scppl.reproduce",
]

STUDY_FLOORS = [
    ["scppl.studies.runs"],
    ["scppl.studies.outputs"],
    ["scppl.studies.study"],
    ["scppl.studies.references", "scppl.studies.sweeps"],
    ["scppl.studies.main", "scppl.studies.horizon", "scppl.studies.beta", "scppl.studies.ablation"],
    ["scppl.studies.long_routes", "scppl.studies.baselines", "scppl.studies.competence"],
    ["scppl.studies.registry"],
]
"""The study layer bottom up: the shared machinery (run specs and directories, what a run
directory holds, what a study is, the reference rows and sweeps), the studies, the main
study's variants, the registry. Each module imports none of its own floor or above."""
STUDY_CONSUMERS = {"scppl.reproduce", "scppl.cli"}
"""The only modules outside ``scppl.studies`` that may import it."""


def _module_files() -> dict[str, Path]:
    files = {}
    for path in sorted((SRC / PACKAGE).rglob("*.py")):
        parts = list(path.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        files[".".join(parts)] = path
    return files


MODULES = _module_files()


def _is_package(name: str) -> bool:
    return MODULES.get(name, Path()).name == "__init__.py"


def _with_parents(name: str) -> set[str]:
    """``a.b.c`` and the packages its import runs: ``a``, ``a.b``."""
    parts = name.split(".")
    return {".".join(parts[:i]) for i in range(1, len(parts) + 1)}


@cache
def direct_imports(module: str) -> frozenset[str]:
    """The ``scppl`` modules that ``module``'s own import statements import."""
    tree = ast.parse(MODULES[module].read_text(), filename=str(MODULES[module]))
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                found |= _with_parents(alias.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: from the module's package, up level - 1
                package = module if _is_package(module) else module.rpartition(".")[0]
                parts = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(parts + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            found |= _with_parents(base)
            for alias in node.names:  # ``from scppl import metrics`` imports a module
                if f"{base}.{alias.name}" in MODULES:
                    found.add(f"{base}.{alias.name}")
    found.discard(module)
    return frozenset(n for n in found if n == PACKAGE or n.startswith(PACKAGE + "."))


def _edges(module: str) -> frozenset[str]:
    return direct_imports(module)


def _within(name: str, target: str) -> bool:
    return name == target or name.startswith(target + ".")


def import_chain(start: str, target: str) -> list[str] | None:
    """The shortest chain of imports from ``start`` to ``target`` (or a submodule of it)."""
    seen = {start: [start]}
    queue = deque([start])
    while queue:
        module = queue.popleft()
        for dep in sorted(_edges(module)):
            if dep in seen or dep not in MODULES:
                continue  # ``scppl._native`` and friends: compiled, no imports to follow
            seen[dep] = [*seen[module], dep]
            if _within(dep, target):
                return seen[dep]
            queue.append(dep)
    return None


def _assert_never_imports(lower: str, upper: str) -> None:
    assert lower in MODULES, f"{lower} has moved: update this test"
    chain = import_chain(lower, upper)
    assert chain is None, f"{lower} imports {upper}: {' -> '.join(chain or [])}"


def test_the_graph_is_read():
    assert MODULES.keys() >= {*ENVIRONMENT, *ABOVE_ENVIRONMENT, "scppl"}
    assert "scppl.rollout" in direct_imports("scppl.viz")
    assert {"scppl", "scppl.checkpoint"} <= direct_imports("scppl.rollout")  # in functions
    # ``from scppl import metrics``
    assert "scppl.metrics" in direct_imports("scppl.studies.ablation")


@pytest.mark.parametrize("upper", ABOVE_ENVIRONMENT)
@pytest.mark.parametrize("lower", ENVIRONMENT)
def test_environment_imports_nothing_above_it(lower: str, upper: str):
    _assert_never_imports(lower, upper)


def test_viz_does_not_import_evaluate():
    _assert_never_imports("scppl.viz", "scppl.evaluate")


@pytest.mark.parametrize("upper", ["scppl.evaluate", "scppl.viz", "scppl.reproduce"])
def test_rollout_imports_nothing_that_consumes_episodes(upper: str):
    _assert_never_imports("scppl.rollout", upper)


EPISODE_LOOP_USERS = [
    "scppl.train",
    "scppl.collection",
    "scppl.rollout",
    "scppl.diagnose",
    "scppl.teleop.session",
]


@pytest.mark.parametrize("upper", [*ABOVE_ENVIRONMENT[1:], "scppl.planning", "scppl.teleop"])
def test_the_episode_loop_sits_below_everything_that_drives_it(upper: str):
    _assert_never_imports("scppl.episode", upper)


@pytest.mark.parametrize("user", EPISODE_LOOP_USERS)
def test_training_evaluation_and_teleop_step_through_the_one_episode_loop(user: str):
    assert "scppl.episode" in direct_imports(user)
    source = MODULES[user].read_text()
    assert "env.step(" not in source  # no episode loop of their own
    assert "* 1_000_003" not in source  # the reset-seed rule is episode.episode_seed


def test_surface_height_is_defined_once():
    defining = [m for m, p in MODULES.items() if "def surface_height(" in p.read_text()]
    assert defining == ["scppl.planning.planner"]


def test_routes_plan_with_the_planning_layer_not_the_expert():
    imports = direct_imports("scppl.routes")
    assert not any(_within(n, "scppl.expert") for n in imports)
    assert any(_within(n, "scppl.planning") for n in imports)


def test_planning_sits_below_env_and_expert():
    planning = [m for m in _module_files() if _within(m, "scppl.planning")]
    assert len(planning) >= 3
    for module in planning:
        for target in ("scppl.expert", "scppl.env", "scppl.routes", "scppl.algorithms"):
            assert not any(_within(n, target) for n in direct_imports(module)), (module, target)


def test_nothing_below_the_cli_imports_teleop():
    teleop = [m for m in MODULES if _within(m, "scppl.teleop")]
    assert {"scppl.teleop.input", "scppl.teleop.window", "scppl.teleop.session"} <= set(teleop)
    for module in MODULES:
        if module == "scppl.cli" or _within(module, "scppl.teleop"):
            continue
        _assert_never_imports(module, "scppl.teleop")


def test_the_demonstration_reader_needs_no_window_code():
    # ``scppl train --demos`` reads datasets through scppl.datasets: no pygame, no teleop.
    _assert_never_imports("scppl.datasets", "scppl.teleop")
    _assert_never_imports("scppl.train", "scppl.teleop")
    tree = ast.parse(MODULES["scppl.datasets"].read_text())
    imported = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    imported |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    assert "minari" in imported and not any(m.startswith("pygame") for m in imported)


def test_every_study_module_has_a_floor():
    studies = {m for m in MODULES if m.startswith("scppl.studies.")}
    assert studies == {m for floor in STUDY_FLOORS for m in floor}


def test_nothing_below_the_study_layer_imports_it():
    for module in MODULES:
        if _within(module, "scppl.studies") or module in STUDY_CONSUMERS:
            continue
        _assert_never_imports(module, "scppl.studies")


def test_the_studies_package_imports_nothing():
    # Importing one study module runs scppl/studies/__init__.py: it must not import them all.
    assert direct_imports("scppl.studies") == frozenset()


@pytest.mark.parametrize("level", range(len(STUDY_FLOORS)))
def test_the_study_layer_imports_one_way(level: int):
    for module in STUDY_FLOORS[level]:
        for upper in [m for floor in STUDY_FLOORS[level:] for m in floor if m != module]:
            _assert_never_imports(module, upper)


def test_the_job_runner_knows_no_study():
    _assert_never_imports("scppl.jobs", "scppl.reproduce")
    _assert_never_imports("scppl.jobs", "scppl.studies")
