"""Benchmarks, run by ``twr bench NAME`` (``twr bench --list`` names them).

Each benchmark is a module with ``run(options, log) -> str``, registered with its summary
and options in :mod:`twr.bench.registry`; the string is its section of BENCHMARKS.md,
which :mod:`twr.bench.report` heads with the command and the machine and writes between
the section's markers. Shared measurements: :mod:`twr.bench.physics` (bare physics, the
replay of a run, the closed loop) and :mod:`twr.bench.process` (whole processes).
"""
