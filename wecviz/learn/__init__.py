"""Surrogate learning: MS training data on Dask, query-by-committee loop, training, validation.

Modules:

* :mod:`wecviz.learn.space`: the training domain (plant, spacing, wave angle) and samplers.
* :mod:`wecviz.learn.training_data`: MS sample generation (one task per plant point), the resumable
  on-disk store (one NetCDF file per batch) and the Dask runner.
* :mod:`wecviz.learn.train`: committee training (bootstrap + random initialisation).
* :mod:`wecviz.learn.qbc`: the query-by-committee active-learning loop (``wecviz train``).
* :mod:`wecviz.learn.distill`: one student network per pair family on the committee mean (``wecviz distill``).
* :mod:`wecviz.learn.validation`: the p_v validation study (``wecviz validate``).

Inference lives in :mod:`wecviz.hydro.surrogate` (the library never needs this package
to evaluate designs).
"""
