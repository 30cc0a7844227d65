"""The benchmark harness behind ``softbody bench`` (bench/cli.py): sweeps through the
Simulation API, their result files, the figures and the tables of docs/performance.md."""
