"""demcal.calibrate: the calibration campaign (docs/calibrate.md, docs/design.md §2 and §10).

- :mod:`~demcal.calibrate.campaign` the pipeline: check → targets → lock → strategy →
  calibration.json, report, status.json
- :mod:`~demcal.calibrate.strategy` the one interface to a strategy and the registry of names
- :mod:`~demcal.calibrate.study`    the study's strategy: screening → Box-Behnken → model →
  optimizer → replicated verification → refinement rounds
- :mod:`~demcal.calibrate.bayes`    the sequential Bayesian strategy
- :mod:`~demcal.calibrate.runs`     the run helpers both strategies share, the fail-fast watch
- :mod:`~demcal.calibrate.verdict`  noise, replicated verification, the verdict's next step
- :mod:`~demcal.calibrate.context`  the Context a strategy gets and the CampaignResult it fills
- :mod:`~demcal.calibrate.targets`  the target AoR(s)
- :mod:`~demcal.calibrate.store`    SQLite run store (run key → result; finished runs never re-run)
- :mod:`~demcal.calibrate.runner`   parallel runs (local processes or a Dask cluster)
- :mod:`~demcal.calibrate.status`   OUT/status.json
- :mod:`~demcal.calibrate.report`   report.html, PNGs, CSVs
"""
