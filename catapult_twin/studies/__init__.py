"""Studies on the offline model: the paper's reproduction, parameter sweeps, launch-log reports, plots.

Imports ``model`` and the ROS-free parts of ``log`` (the reader); never rclpy. Plots use matplotlib's
Agg backend through ``pyplot()``, so the model never imports matplotlib.
"""
