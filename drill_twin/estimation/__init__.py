"""The virtual downhole sensor: the bit's speed and torque from surface measurements alone.

Pure core (no ROS), over `drill_twin.model` (the string, the bit law and solver, the cutting),
`drill_twin.analysis` (regimes, severity) and `drill_twin.control` (the sensor model):

* `stream`: the surface stream (`SurfaceStream`) and its checks (`check_stream`);
* `hindcast`: the bit and the string T behind the newest sample, by the Riemann invariants;
* `estimator`: hindcast, nowcast (a shadow bit and its prediction over the delay), ensemble std,
  regime and severity per sample (`estimate`, `EstimatorConfig`, `Estimate`);
* `streaming`: the same estimate one sample at a time (`StreamEstimator`, for a node);
* `baselines`: 'bit speed = surface speed' and the lumped two-inertia observer;
* `rig`: the twin read as a rig reads it (the truth and the surface stream of a benchmark);
* `score`: errors, stick detection and onset delays against a truth.

docs/estimator.md describes the method and its benchmark.
"""
