"""The studies shown in docs/studies.md: the explicit step's stability map and the
hanging chain's sag, each a figure in docs/figures/; prints the map's wall time here
and on a 2-worker Dask cluster of this machine.

    python scripts/study_figures.py [--no-cluster]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd
import softbody
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter  # no pyplot: no GUI backend, none needed
from softbody import stability
from softbody.machine import cpu_model
from softbody.study import sweep

FIGURES = Path(__file__).resolve().parent.parent / "docs" / "figures"
MAP_BASE = softbody.Config(rows=16, cols=16)
MAP_AXES = {
    "mass": [0.01, 0.04],
    "dt": [float(x) for x in np.geomspace(0.002, 0.05, 24)],
    "spring_coeff": [float(x) for x in np.geomspace(0.3, 3000, 32)],
}
MAP_STEPS = 2000
CHAIN_ROWS = 10


def stability_map(client=None) -> tuple[pd.DataFrame, float]:
    start = time.perf_counter()
    table = sweep(MAP_AXES, MAP_BASE, steps=MAP_STEPS, every=200, client=client, progress=True)
    return table, time.perf_counter() - start


def boundary(mass: float, dts: np.ndarray, relaxed: bool) -> np.ndarray:
    """spring_coeff where the stability sum reaches the limit (stability.py's rule: the
    spring term is linear in spring_coeff); relaxed: its K = 4 spring_coeff bound."""
    out = []
    for dt in dts:
        cfg = MAP_BASE.replace(mass=mass, dt=float(dt), spring_coeff=1.0)
        room = stability.STABILITY_LIMIT - stability.damping_term(cfg)
        out.append((2 if relaxed else 1) * room / stability.spring_term(cfg))
    return np.array(out)


def plot_map(table: pd.DataFrame, path: Path) -> None:
    masses = MAP_AXES["mass"]
    dts, coeffs = np.array(MAP_AXES["dt"]), np.array(MAP_AXES["spring_coeff"])
    fig = Figure(figsize=(11, 4.6), layout="constrained")
    axes = fig.subplots(1, len(masses), sharey=True)
    norm = LogNorm(1, MAP_STEPS)
    for ax, mass in zip(axes, masses, strict=True):
        part = table[table["mass"] == mass]
        step = part.pivot(index="spring_coeff", columns="dt", values="diverged_step")
        cells = step.to_numpy(dtype=float, na_value=np.nan)
        ax.pcolormesh(dts, coeffs, np.isnan(cells), cmap="Greys", vmin=0, vmax=4, shading="nearest")
        mesh = ax.pcolormesh(dts, coeffs, cells, cmap="magma", norm=norm, shading="nearest")
        fine = np.geomspace(dts[0], dts[-1], 200)
        ax.plot(fine, boundary(mass, fine, False), "c-", lw=2, label="K = 8 spring_coeff (bound)")
        ax.plot(fine, boundary(mass, fine, True), "c--", lw=2, label="K = 4 spring_coeff (relaxed)")
        ax.set(xscale="log", yscale="log", xlabel="dt (s)", title=f"mass = {mass} kg per point")
        ax.set_ylim(coeffs[0], coeffs[-1])
        ax.xaxis.set_minor_formatter(NullFormatter())
    axes[0].set_ylabel("spring_coeff (N/m)")
    axes[0].legend(loc="lower left", fontsize=8)
    fig.colorbar(mesh, ax=axes, label="step at which it diverged (grey: stable)")
    fig.suptitle(
        f"Explicit step stability, {MAP_BASE.rows}x{MAP_BASE.cols} cloth pinned at its corners, "
        f"{MAP_STEPS} steps, damping_coeff = {MAP_BASE.damping_coeff}"
    )
    fig.savefig(path, dpi=110)


def plot_chain(path: Path) -> None:
    base = softbody.Config(rows=CHAIN_ROWS, cols=1, pin="top")
    coeffs = np.geomspace(1.0, 90.0, 12)
    table = sweep({"spring_coeff": list(coeffs)}, base, steps=20_000, records=["sag"])
    # Spring i carries the weight of the CHAIN_ROWS - 1 - i points below it.
    fine = np.geomspace(coeffs[0], coeffs[-1], 200)
    weight = base.mass * base.gravity * CHAIN_ROWS * (CHAIN_ROWS - 1) / 2
    fig = Figure(figsize=(6, 6), layout="constrained")
    ax, err = fig.subplots(2, 1, sharex=True)
    ax.plot(fine, weight / fine, "k-", label="closed form m g n (n - 1) / (2 k)")
    ax.plot(coeffs, table["sag"], "o", color="tab:red", label="sweep, 20000 steps")
    ax.set(xscale="log", yscale="log", ylabel="sag of the lowest point (m)")
    ax.set_title(f"A {CHAIN_ROWS}-point chain pinned at the top, dt = {base.dt} s")
    ax.legend()
    err.plot(coeffs, table["sag"] / (weight / coeffs) - 1, "o-", color="tab:red")
    # float32 rests once no point's net force moves it by half an ulp in a step: the
    # sag is then off by at most ulp(y) / (g dt^2) of itself.
    y = np.float32(table["sag"].max() + CHAIN_ROWS - 1)  # the lowest point's |y|
    bound = float(np.spacing(y)) / (base.gravity * base.dt**2)
    err.axhspan(-bound, bound, color="0.9", label="float32 resting bound ulp(y) / (g dt²)")
    err.axhline(0, color="k", lw=0.5)
    err.legend(loc="lower right", fontsize=8)
    err.set(xscale="log", xlabel="spring_coeff (N/m)", ylabel="relative error")
    fig.savefig(path, dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--no-cluster", action="store_true", help="skip the Dask timing")
    args = parser.parse_args()
    FIGURES.mkdir(parents=True, exist_ok=True)
    plot_chain(FIGURES / "study-chain-sag.png")
    table, local = stability_map()
    plot_map(table, FIGURES / "study-stability-map.png")
    diverged = int(table["diverged_step"].notna().sum())
    print(f"{cpu_model()}: {len(table)} members ({diverged} diverged), local {local:.2f} s")
    if args.no_cluster:
        return
    import distributed

    with (
        distributed.LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=":0") as c,
        distributed.Client(c) as client,
    ):
        again, wall = stability_map(client)
    pd.testing.assert_frame_equal(again, table)
    print(f"2-worker LocalCluster: {wall:.2f} s (the same table)")


if __name__ == "__main__":
    main()
