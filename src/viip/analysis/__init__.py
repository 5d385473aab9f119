"""Analysis of run logs, from simulator truth:

* :mod:`.series`   helpers every motion shares (intervals, moving averages, ZMP margins)
* :mod:`.stand`, :mod:`.jump`, :mod:`.step`  each motion's events and metrics
* :mod:`.metrics`  the table of metrics per motion, :func:`compute_metrics`
* :mod:`.plots`, :mod:`.jump_plots`, :mod:`.step_plots`, :mod:`.snapshots`  the pictures
  (matplotlib and MuJoCo's renderer are only imported by these)
"""
