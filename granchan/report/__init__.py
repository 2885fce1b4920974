"""The reproduction report (figures/REPORT.md).

- :mod:`~granchan.report.paper`: the paper's numbers and how they are
  measured from simulated runs (the headline table);
- :mod:`~granchan.report.study`: the open-choices study (every combination
  of the model details the paper leaves open, re-measured);
- :mod:`~granchan.report.markdown`: writes those measurements as tables;
- :mod:`~granchan.report.write`: measures, renders and writes the file.

``python -m granchan.report -o figures/REPORT.md`` (``make report``) runs them all.
"""
