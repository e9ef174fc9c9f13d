"""demcal.calibrate: the calibration campaign (docs/calibrate.md, docs/design.md §2 and §10).

- :mod:`~demcal.calibrate.store`    SQLite run store (run key → result; finished runs never re-run)
- :mod:`~demcal.calibrate.runner`   parallel DEM runs (local processes or a Dask cluster)
- :mod:`~demcal.calibrate.campaign` the pipeline: target → screening → Box-Behnken → model →
  optimizer → verification
- :mod:`~demcal.calibrate.report`   report.html, PNGs, CSVs, calibration.json
"""
