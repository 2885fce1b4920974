"""Measured data -> fitted model constants with uncertainties.

- :mod:`~granchan.fitting.objective`: residuals between a simulation and a
  measured data set (peaks or waveforms);
- :mod:`~granchan.fitting.fit`: least-squares fits, standard errors, profiles;
- :mod:`~granchan.fitting.synth`: synthetic measured data from a simulation.
"""
