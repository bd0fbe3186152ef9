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
