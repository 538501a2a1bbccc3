"""Studies on the offline model: the paper's reproduction, parameter sweeps, Monte-Carlo dispersion,
sensitivity, calibration from launch logs, launch-log reports, plots.

Imports ``model`` and the ROS-free parts of ``log`` (the reader, the physics channel); never rclpy.
Plots use matplotlib's Agg backend through ``pyplot()``, so the model never imports matplotlib.
Dask (``runners``), SALib (``sensitivity``) and pyarrow (``montecarlo_output``) are optional
(``pip install 'catapult_twin[studies]'``), imported only when asked for.

- ``paper``: the data of the paper's Figures 6-12 and its claims (docs/model.md §14).
- ``figures``: Figures 6-12 drawn from that data.
- ``reproduce``: ``reproduce(out)``: the figures and ``claims.md`` written to a folder.
- ``sweep``, ``sweep_plot``: grids over one or two keys through the batch API; their plots.
- ``report``: a launch log's figure and summary; a table of a directory of logs.
- ``montecarlo``, ``montecarlo_output``, ``montecarlo_plot``: Monte-Carlo dispersion: the study,
  its tables and summary, its figures.
- ``sampling``, ``sensitivity``: ``KEY=DIST`` inputs truncated to each key's range; rank
  correlation and Sobol indices.
- ``calibrate``, ``calibration_data``, ``calibration_model``, ``calibration_output``: fitting
  parameters to launch logs: the fit, what it reads, the residuals, what it writes.
- ``random_set``: random configurations across the documented ranges (the "wide set").
- ``runners``: where a study's chunks run: this process, worker processes, or a Dask cluster.
- ``pyplot``: matplotlib on the Agg backend.
"""
