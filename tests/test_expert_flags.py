"""``--expert {path,field}``: ``scppl evaluate`` builds its backend with it, ``scppl train``
maps it onto ``TrainConfig.expert_entry_point`` (no run is trained or evaluated here)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

from scppl import cli, evaluate
from test_evaluate import ROUTES, FakeBackend


@pytest.fixture
def captured(monkeypatch) -> dict:
    seen: dict = {}

    def fake_evaluate_run(run_dir, **kw):
        seen.update(kw)
        return {}

    monkeypatch.setattr(evaluate, "evaluate_run", fake_evaluate_run)
    return seen


@pytest.mark.parametrize(
    "flag, kind", [([], "field"), (["--expert", "field"], "field"), (["--expert", "path"], "path")]
)
def test_evaluate_builds_its_backend_with_the_expert(tmp_path: Path, captured, flag, kind):
    argv = ["evaluate", "--policy", "expert", *flag, "--out", str(tmp_path)]
    assert cli.main(argv) == 0
    assert type(captured["backend"]) is evaluate.Backend
    assert captured["backend"].expert == kind


def test_evaluate_rejects_an_unknown_expert():
    with pytest.raises(SystemExit):
        cli.build_parser(with_train=False).parse_args(["evaluate", "--expert", "astar"])


def test_eval_json_names_the_backends_expert(tmp_path: Path):
    result = evaluate.evaluate_run(
        tmp_path,
        routes=ROUTES[:1],
        workers=1,
        backend=FakeBackend(expert="field"),
        spec=evaluate.AgentSpec(kind="expert"),
        progress=False,
        log=None,
    )
    assert result["expert"] == "field"
    assert json.loads((tmp_path / evaluate.EVAL_JSON).read_text())["expert"] == "field"


def _train_config(*argv: str):
    from scppl.train_config import add_train_arguments, config_from_args

    parser = argparse.ArgumentParser()
    add_train_arguments(parser)
    return config_from_args(parser.parse_args(list(argv)))


def test_train_expert_flag_sets_the_entry_point_and_the_hash():
    from scppl.studies.runs import config_hash
    from scppl.train_config import TrainConfig

    default = _train_config()
    assert default == TrainConfig() and default.expert_entry_point == "scppl.expert:FieldExpert"
    field = _train_config("--expert", "field")
    assert field == default and config_hash([], field) == config_hash([], default)
    path = _train_config("--expert", "path")
    assert path.expert_entry_point == "scppl.expert:Expert"
    assert config_hash([], path) != config_hash([], default)
    same = _train_config("--expert", "path", "--expert-entry-point", "scppl.expert:Expert")
    assert same == path


def test_train_expert_flag_contradicting_the_entry_point_is_a_config_error():
    from scppl.errors import ConfigError

    with pytest.raises(ConfigError, match="--expert field"):
        _train_config("--expert", "field", "--expert-entry-point", "fake_env:FakeExpert")
    with pytest.raises(SystemExit):
        _train_config("--expert", "astar")


def test_the_field_entry_point_resolves_to_the_field_expert():
    from scppl.expert import FieldExpert
    from scppl.train import resolve
    from scppl.train_config import EXPERT_ENTRY_POINTS

    assert resolve(EXPERT_ENTRY_POINTS["field"]) is FieldExpert
