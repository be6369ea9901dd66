"""The speed benchmark of tendonvib (run from a clone as ``python -m benchmarks``; not installed).

The 60-s, 20-kHz multisine experiment with the stiff rod, against the same experiment with the
previous 337 Hz rod and on a drawn (realistic) rig, against the peers a user would pick (fmpy's
``simulate_fmu``, a plain fmpy loop, libcosim as shipped), against the project's own Python
engine and against a C floor, on the same FMUs and connections; then how the cost scales and how
a Monte Carlo sweep scales on Dask workers. Targets are ratios measured in the same run.

Modules: :mod:`~benchmarks.systems` (what is simulated), :mod:`~benchmarks.routes` (the
project's routes and the C floor), :mod:`~benchmarks.floor` and :mod:`~benchmarks.native` (the
C floor and the benchmark's C files), :mod:`~benchmarks.peers` (fmpy),
:mod:`~benchmarks.libcosim_route`, :mod:`~benchmarks.scaling`, :mod:`~benchmarks.sweep_scaling`,
:mod:`~benchmarks.targets`, :mod:`~benchmarks.report` (Markdown, README block, JSON),
:mod:`~benchmarks.suite` (the run) and :mod:`~benchmarks.command` (``python -m benchmarks``).
"""
