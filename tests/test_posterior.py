"""The posterior by emcee: for a one-parameter fit that is nearly linear in its
constant it must agree with least squares (median at the optimum, 68% interval
about +-1 standard error), evaluate its walkers in batches, and save its chain."""

import numpy as np
import pytest

from conftest import CHAIN22

from granchan.errors import ConfigError
from granchan.fitting.fit import fit
from granchan.fitting.parameters import parse_parameter
from granchan.fitting.pool import SimulationPool
from granchan.fitting.posterior import sample_posterior, write_samples
from granchan.fitting.problem import FitProblem
from granchan.fitting.synth import synthesize
from granchan.io.atomic import write_text
from granchan.io.measured import read_measured
from granchan.model.config import load_config


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    config = load_config(text=CHAIN22, name="chain22")
    path = write_text(tmp_path_factory.mktemp("post") / "m.csv",
                      synthesize(config, peaks=True, seed=3))
    problem = FitProblem(config, read_measured(path))
    result = fit(problem, [parse_parameter("contact.axial_damping=4e-3:0:0.05", config)],
                 workers=1)
    return problem, result


def test_posterior_agrees_with_least_squares(fitted, monkeypatch):
    problem, result = fitted
    batches = []
    original = SimulationPool.simulate_batch

    def counting(self, configs):
        batches.append(len(configs))
        return original(self, configs)

    monkeypatch.setattr(SimulationPool, "simulate_batch", counting)
    post = sample_posterior(problem, result, steps=30, walkers=8, workers=1, seed=1)
    assert post.chain.shape == (30, 8, 1) and post.simulations == sum(batches)
    assert batches[0] == 8 and max(batches[1:]) == 4  # then half the ensemble per call
    (summary,) = post.summary()
    value, error = result.values[0], result.stderr[0]
    assert abs(summary["median"] - value) < 0.5 * error
    lo, hi = summary["credible_68"]
    assert 0.6 * error < 0.5 * (hi - lo) < 1.6 * error
    lo95, hi95 = summary["credible_95"]
    assert lo95 < lo < hi < hi95
    assert 0.2 < post.acceptance < 0.9 and np.all(post.autocorrelation > 0)


def test_samples_file_and_bad_settings(fitted, tmp_path):
    problem, result = fitted
    post = sample_posterior(problem, result, steps=4, walkers=2, workers=1)
    path = tmp_path / "chain.csv"
    write_samples(path, post)
    lines = path.read_text().splitlines()
    assert lines[1] == "step,walker,contact.axial_damping,log_prob" and len(lines) == 2 + 8
    assert post.warnings() and "fewer than 20 autocorrelation times" in post.warnings()[0]
    with pytest.raises(ConfigError, match="--steps"):
        sample_posterior(problem, result, steps=2)
