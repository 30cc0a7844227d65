"""The benchmark harness: sweeps through the Simulation API, results, figures, report.

``softbody bench cpu|gpu|graphics|baseline`` measure and write JSON + CSV into
benches/results; ``softbody bench plot`` turns result files into docs/figures (and,
with ``--doc``, fills the tables of docs/performance.md). See docs/performance.md.
"""
