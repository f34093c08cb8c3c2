"""Overrides: the one grammar of --set, applied to the document and validated as the file is;
the digest a role checks covers them; a Config's copy is validated too."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from swarm.config.model import ConfigError, load_config, read_config
from swarm.config.overrides import (
    Override,
    OverrideError,
    apply_overrides,
    file_digest,
    overrides_of,
    parse_override,
)

ROOT = Path(__file__).resolve().parents[3]
ONE = ROOT / "configs" / "one_leader.toml"


@pytest.mark.parametrize(("text", "path", "value"), [
    ("formation.k_a=1", "formation.k_a", 1),
    ("robots[0].start=[0, 125, 0.5]", "robots[0].start", [0, 125, 0.5]),
    ("run.mode=realtime", "run.mode", "realtime"),
    ('run.mode="lockstep"', "run.mode", "lockstep"),
    ("realism.pose_sigma = 0.5", "realism.pose_sigma", 0.5),
])
def test_the_grammar(text: str, path: str, value: object):
    o = parse_override(text)
    assert (o.path, o.value) == (path, value)
    assert parse_override(o.text) == o


@pytest.mark.parametrize(("text", "why"), [
    ("formation", "expected PATH=VALUE"),
    ("=1", "expected PATH=VALUE"),
    ("formation..k_a=1", "not a dotted path"),
    ("formation.k_a=[1,", "is not a TOML value"),
])
def test_a_malformed_override_is_one_line(text: str, why: str):
    with pytest.raises(OverrideError, match=why):
        parse_override(text)


def test_seed_and_duration_are_overrides_and_a_path_set_twice_is_refused():
    assert overrides_of(["formation.k_a=2"], seed=3, duration=5.0) == [
        Override("formation.k_a", 2), Override("run.seed", 3), Override("run.duration", 5.0)]
    with pytest.raises(OverrideError, match=r"run\.seed: set twice"):
        overrides_of(["run.seed=1"], seed=2)


def test_apply_leaves_the_document_alone():
    doc = {"run": {"seed": 0}}
    assert apply_overrides(doc, [Override("run.seed", 4), Override("realism.pose_sigma", 1)]) \
        == {"run": {"seed": 4}, "realism": {"pose_sigma": 1}}
    assert doc == {"run": {"seed": 0}}


def test_read_config_validates_overrides_as_the_file_and_names_the_set():
    cfg, data = read_config(ONE, overrides=overrides_of(["formation.k_a=2"], seed=7))
    assert (cfg.formation.k_a, cfg.run.seed) == (2, 7)
    assert data == ONE.read_bytes()
    for text, line in [
        ("potential.c=200", "--set potential.c=200: potential.c: must be < r_d"),
        ("formation.k_a=true", "--set formation.k_a=true: formation.k_a: Input should be a "
                               "valid number"),
        ("formaton.k_a=1", "--set formaton.k_a=1: formaton: unknown key (did you mean "
                           "formation?)"),
        ("robots[9].start=[0,0,0]", "--set robots[9].start: robots[9] does not exist"),
    ]:
        with pytest.raises(ConfigError) as err:
            read_config(ONE, overrides=[parse_override(text)])
        assert err.value.problems[0].startswith(line), err.value.problems


def test_the_digest_covers_the_file_and_the_overrides():
    data = ONE.read_bytes()
    plain = file_digest(data)
    assert plain == hashlib.sha256(data).hexdigest()
    k2 = [parse_override("formation.k_a=2")]
    assert file_digest(data, k2) not in (plain, file_digest(data, [
        parse_override("formation.k_a=3")]))
    read_config(ONE, file_digest(data, k2), overrides=k2)
    with pytest.raises(ConfigError, match="not the config that was checked"):
        read_config(ONE, plain, overrides=k2)
    with pytest.raises(ConfigError, match="not the config that was checked"):
        read_config(ONE, file_digest(data, k2))


def test_a_copy_of_a_config_is_validated():
    cfg = load_config(ONE)
    with pytest.raises(ConfigError, match=r"potential.c: must be < r_d"):
        cfg.model_copy(update={"potential": cfg.potential.model_copy(update={"c": 200})})
    with pytest.raises(ConfigError, match=r"potential.c: must be < r_d"):
        cfg.updated({"potential.c": 200})
    assert cfg.updated({"formation.k_a": 2.5}).formation.k_a == 2.5
    assert cfg.model_copy(update={"run": cfg.run.model_copy(update={"seed": 9})}).run.seed == 9
    assert cfg.model_copy() == cfg
