"""Measured data -> fitted model constants with uncertainties.

- :mod:`~granchan.fitting.parameters`: the constants to fit (``--param``, ``--profile``);
- :mod:`~granchan.fitting.objective`: residuals between a simulation and a
  measured data set (peaks or waveforms);
- :mod:`~granchan.fitting.gains`: sensor calibration gains in the error model;
- :mod:`~granchan.fitting.problem`: config + data + target -> residuals;
- :mod:`~granchan.fitting.pool`: the batches of simulations a fit runs;
- :mod:`~granchan.fitting.fit`: least-squares fits, standard errors, profiles;
- :mod:`~granchan.fitting.posterior`: the Bayesian posterior (emcee);
- :mod:`~granchan.fitting.report`: JSON results and warnings;
- :mod:`~granchan.fitting.synth`: synthetic measured data from a simulation.
"""
