"""What a result becomes: the browser replay, figures, CSV and JSON files.

* :mod:`.replay`: a self-contained HTML page with a meshcat scene
  (:func:`replay_html`, :func:`replay_html_cases`); meshcat is imported
  only when a page is built;
* :mod:`.plots`: matplotlib figures (:func:`~.plots.write_plots`),
  matplotlib imported only when drawing;
* :mod:`.writers`: CSV samples and JSON;
* :mod:`.ros`: ROS 2 ``JointTrajectory`` data, YAML and rosbag2 (PyYAML
  and rosbags imported only when writing);
* :mod:`.naming`: the one rule for file names from case labels.
"""

from .replay import replay_html, replay_html_cases
from .writers import write_csv, write_json

__all__ = ["replay_html", "replay_html_cases", "write_csv", "write_json"]
