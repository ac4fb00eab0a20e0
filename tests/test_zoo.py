"""RL Baselines3 Zoo trains FLLWRLanding-v0 with the package's hyper-parameters (fllwr_gym.zoo)."""

import subprocess
import sys

import pytest

pytest.importorskip("rl_zoo3", reason="the zoo extra (pip install 'fllwr-gym[zoo]') is not installed")


def test_rl_zoo3_trains_and_saves_a_sac_policy(tmp_path):
    command = [
        sys.executable, "-m", "rl_zoo3.train", "--algo", "sac", "--env", "FLLWRLanding-v0",
        "--gym-packages", "fllwr_gym", "-conf", "fllwr_gym.zoo", "-n", "24",
        "--hyperparams", "learning_starts:8", "batch_size:8",
        "--eval-freq", "-1", "-f", "logs", "--seed", "0",
    ]  # fmt: skip
    done = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    run = tmp_path / "logs" / "sac" / "FLLWRLanding-v0_1"
    assert (run / "FLLWRLanding-v0.zip").is_file()
    episodes = (run / "0.monitor.csv").read_text().splitlines()[2:]  # a JSON header, then the columns
    assert len(episodes) == 24  # one landing per episode

    from stable_baselines3 import SAC

    model = SAC.load(run / "FLLWRLanding-v0.zip")
    assert model.observation_space.shape == (9,) and model.action_space.shape == (11,)
