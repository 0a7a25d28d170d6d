"""GuideInit: a benchmark for when and whom a service robot should offer wayfinding guidance.

The packages: ``guide_env`` (the environments), ``baselines`` (the scripted agents), ``agents``
(learned initiators) and ``harness`` (the benchmark). ``python -m guideinit`` is the
``guideinit`` command (:mod:`harness.command`).
"""
