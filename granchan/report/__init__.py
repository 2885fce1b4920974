"""The reproduction report (figures/REPORT.md).

- :mod:`~granchan.report.study`: measures the paper's numbers and the
  open-choices study from simulated runs;
- :mod:`~granchan.report.markdown`: writes those measurements as tables.

``python -m granchan.report -o figures/REPORT.md`` (``make report``) runs both.
"""
