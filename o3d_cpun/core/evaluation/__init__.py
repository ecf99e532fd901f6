"""Evaluation: seeded synthetic shapes with exact ground truth (:mod:`.shapes`) and the
metrics of a completion against a removed surface (:mod:`.metrics`), for tests,
benchmarks and users who measure their own settings. It may import the rest of the core.
"""
