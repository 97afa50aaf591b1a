import pytest
import torch

from agents import EnvConfig, make_env

torch.set_num_threads(1)

@pytest.fixture
def short() -> EnvConfig:
    """One round of the steps plan: a short horizon (about 300 control steps) ending in success."""
    return EnvConfig(scenario="steps", rounds=1)


@pytest.fixture
def short_env(short):
    env = make_env(short)
    yield env
    env.close()
