"""Studies on the offline model: the paper's reproduction, parameter sweeps, Monte-Carlo dispersion,
sensitivity, calibration from launch logs, launch-log reports, plots.

Imports ``model`` and the ROS-free parts of ``log`` (the reader, the physics channel); never rclpy.
Plots use matplotlib's Agg backend through ``pyplot()``, so the model never imports matplotlib.
Dask (``runners``), SALib (``sensitivity``) and pyarrow (``montecarlo_output``) are optional
(``pip install 'catapult_twin[studies]'``), imported only when asked for.
"""
