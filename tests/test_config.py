"""The env and scenario config files build the env they describe."""

from pathlib import Path

import pytest
from omegaconf import OmegaConf
from omegaconf.errors import ConfigKeyError, ValidationError

from rcmac.envs.config import EnvConfig, ScenarioConfig, make_env

CONF = Path(__file__).resolve().parents[1] / "conf"


def load(schema, path):
    return OmegaConf.merge(OmegaConf.structured(schema), OmegaConf.load(path))


@pytest.mark.parametrize("name,hunters", [("a", 1), ("b", 4), ("c", 6), ("random", 4)])
def test_scenario_files_build_their_env(name, hunters):
    env = make_env(load(EnvConfig, CONF / "env" / "default.yaml"),
                   load(ScenarioConfig, CONF / "scenario" / f"{name}.yaml"), num_envs=2)
    assert env.n_hunters == hunters
    assert env.num_envs == 2


def test_default_env_file_matches_the_code_defaults():
    from_file = OmegaConf.to_object(load(EnvConfig, CONF / "env" / "default.yaml"))
    assert from_file == EnvConfig()


def test_overrides_reach_the_env():
    env_cfg = load(EnvConfig, CONF / "env" / "default.yaml")
    env_cfg.game.max_steps = 50
    env_cfg.reward.hunter_terms = {"finish": 1.0}
    sc = load(ScenarioConfig, CONF / "scenario" / "random.yaml")
    sc.n_hunters = 16
    sc.start_jitter = 3.0
    env = make_env(env_cfg, sc, num_envs=5, seed=0)
    assert env.game.max_steps == 50 and env.n_hunters == 16
    assert env.scenario.start_jitter == 3.0
    assert [n for n, _, _ in env.reward_fn.hunter_terms] == ["finish"]


def test_typos_and_wrong_types_fail():
    with pytest.raises(ConfigKeyError, match="max_step"):
        OmegaConf.merge(OmegaConf.structured(EnvConfig), {"game": {"max_step": 3}})
    with pytest.raises(ValidationError):
        OmegaConf.merge(OmegaConf.structured(EnvConfig), {"num_envs": "many"})
    with pytest.raises(ValueError, match="capture_rule"):
        make_env({**OmegaConf.to_container(OmegaConf.structured(EnvConfig)),
                  "game": {"capture_rule": "touch"}}, {"name": "A"})


# ---- one source of defaults: every YAML default equals its dataclass default
def _yaml(path):
    data = OmegaConf.to_container(OmegaConf.load(path), resolve=False)
    data.pop("defaults", None)
    return data


@pytest.mark.parametrize("name", ["rcmac", "masac", "maddpg", "scripted"])
def test_agent_files_restate_their_dataclass_defaults(name):
    from dataclasses import asdict

    from rcmac.algorithms import algorithm_class

    assert _yaml(CONF / "agent" / f"{name}.yaml") == asdict(algorithm_class(name).config_class())


def test_train_file_restates_the_train_defaults():
    from dataclasses import asdict

    from rcmac.training.config import TrainConfig

    assert _yaml(CONF / "train" / "default.yaml") == asdict(TrainConfig())


@pytest.mark.parametrize("name", ["csv", "wandb"])
def test_logger_files_change_only_the_backend(name):
    from dataclasses import asdict

    from rcmac.training.config import LoggerConfig

    data, defaults = _yaml(CONF / "logger" / f"{name}.yaml"), asdict(LoggerConfig())
    assert data.pop("backend") == name
    assert {k: defaults[k] for k in data} == data


@pytest.mark.parametrize("name", ["a", "b", "c", "random"])
def test_scenario_files_restate_the_scenario_defaults_they_name(name):
    from dataclasses import asdict

    data, defaults = _yaml(CONF / "scenario" / f"{name}.yaml"), asdict(ScenarioConfig())
    assert set(data) <= set(defaults)
    restated = {k: v for k, v in data.items() if k not in ("name", "n_hunters",
                                                          "hunter_starts")}
    assert {k: defaults[k] for k in restated} == restated


def test_eval_job_defaults_equal_the_training_eval_defaults():
    from dataclasses import asdict

    from rcmac.training.config import EvalConfig, EvalJobConfig

    job, train = asdict(EvalJobConfig()), asdict(EvalConfig())
    shared = set(job) & set(train)
    assert shared >= {"episodes", "deterministic", "hunters", "evader", "seed"}
    assert {k: job[k] for k in shared} == {k: train[k] for k in shared}


def test_train_config_leaves_the_mapping_it_was_built_from_as_it_was():
    # TrainConfig fills in each play, imitate, anchor... entry's defaults on mappings of its
    # own: a config a user (or a test) built it from keeps the keys they wrote
    from rcmac.training.config import TrainConfig

    given = OmegaConf.create({
        "play": {"evader": {"current": 0.5, "scripted": {"evasive": 0.5}}},
        "anchor": {"hunters": {"weight": 10.0}}, "panel_every_batches": 5,
        "curriculum": {"start_scale": {"start": 0.5, "until": 0.5}}})
    before = OmegaConf.to_container(given)
    train = TrainConfig(**{k: v for k, v in given.items()})
    assert OmegaConf.to_container(given) == before
    assert train.play["evader"].prioritize == 0.0 and train.anchor["hunters"].weight == 10.0
