"""The rho sweep: R6's rho, a constant balance (R2 on the buoy) and R7 against the paper's R6, on
paired weathers, judged on the paper's trade-off (mean Fs against time below 25 %)."""

import numpy as np
import pandas as pd
import pytest

from replicate import paper
from replicate.errors import ConfigError
from replicate.experiments.rho_sweep import RHOS, rho_label, sweep_arms
from replicate.experiments.spec import RhoSweepOptions
from replicate.rewards import get_reward


def test_r2_on_the_buoy_is_r6_with_a_constant_rho():
    """R2 = beta Fs + (1 - beta) B is R6 with rho1 = rho2 = rho3 = rho4 = beta, in every band."""
    rng = np.random.default_rng(0)
    fs, b = rng.uniform(0.2, 1, 1000), rng.uniform(0, 1, 1000)
    for beta in (0.3, 0.5, 0.7):
        r6_constant = fs * beta + b * (1 - beta)  # Eq. R6 with the same rho_i in every band
        np.testing.assert_allclose(get_reward("R2").fn(fs, b, beta=beta), r6_constant)


def test_r6_itself_still_refuses_a_constant_rho():
    with pytest.raises(ConfigError, match="rho1 > rho2"):
        get_reward("R6").validate({"rho": [0.5, 0.5, 0.5, 0.5]})


def test_the_sweep_has_the_papers_rho_as_r6_the_others_r7_and_the_constant_balances():
    arms, table = sweep_arms({"rho": list(paper.RHO)}, RhoSweepOptions())
    labels = [a.label for a in arms]
    assert labels == ["R6", *(rho_label(r) for r, _ in RHOS), "R7", "R2 beta=0.3", "R2 beta=0.5", "R2 beta=0.7"]
    assert list(table["reward"]) == labels
    assert (table["why"].str.len() > 0).all()
    for (rho, _), arm in zip(RHOS, arms[1:5]):
        assert arm.reward.name == "R6" and tuple(arm.params["rho"]) == rho
        assert 1 >= rho[0] > rho[1] > rho[2] > rho[3] >= 0
    # the paper's rho is not run twice when options.rhos repeats it
    again, _ = sweep_arms({"rho": list(paper.RHO)}, RhoSweepOptions(rhos=[list(paper.RHO), [1, 0.8, 0.5, 0.2]]))
    assert [a.label for a in again][:3] == ["R6", "R6 rho=1/0.8/0.5/0.2", "R7"]


def test_the_papers_r6_in_the_sweep_runs_the_same_as_in_buoy_rewards(tmp_path, main_in_process):
    """Paired weathers, and the engine's determinism: R6 (and R7) give the same runs whatever arms
    share the batch, so the sweep's differences are those of the rewards alone."""
    common = ("n_seeds=4", "node.days=3", "options.capacities_ah=[3.2]", "options.n_runs=2")
    proc = main_in_process("+exp=rho_sweep", *common, "options.betas=[0.3]", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (out,) = (tmp_path / "data/results").glob("rho_sweep-*")  # not the sweep's own configuration: labelled
    assert {p.name for p in out.glob("*.csv")} == {
        "arms.csv",
        "per_seed.csv",
        "comparison.csv",
        "dominance.csv",
        "learned_by_day.csv",
        "diagnosis.csv",
    }
    assert (out / "rho_sweep.png").stat().st_size > 10_000
    assert "dominates" in (out / "rho_sweep.md").read_text()
    dominance = pd.read_csv(out / "dominance.csv")
    assert set(dominance["dominates"]) <= {*dominance["reward"], "R6", "R7", "neither"}
    assert main_in_process("+exp=buoy_rewards", *common[:3], "options.n_runs=2", cwd=tmp_path).returncode == 0
    sweep = pd.read_csv(out / "per_seed.csv")
    (plain,) = (pd.read_csv(p / "per_seed.csv") for p in (tmp_path / "data/results").glob("buoy_rewards-*"))
    for reward in ("R6", "R7"):
        a = sweep[sweep["reward"] == reward].drop(columns="reference").reset_index(drop=True)
        b = plain[plain["reward"] == reward].drop(columns="reference").reset_index(drop=True)
        pd.testing.assert_frame_equal(a, b)


@pytest.mark.parametrize(
    "args, key",
    [
        (["options.rhos=[[1,0.6,0.6,0]]"], "options.rhos"),
        (["options.rhos=[[1,0.6,0.3]]"], "options.rhos"),
        (["options.betas=[1.5]"], "options.betas"),
        (["options.capacities_ah=5.2"], "options.capacities_ah"),
        (["rewards=[R6]"], "rewards"),
    ],
)
def test_bad_options_of_the_rho_sweep_give_one_line_and_write_nothing(tmp_path, main_in_process, args, key):
    proc = main_in_process("+exp=rho_sweep", *args, "n_seeds=2", "node.days=1", cwd=tmp_path)
    assert proc.returncode == 2 and key in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    assert not (tmp_path / "data/results").exists()
