"""Runs under mpiexec for tests/fluid/test_parallel.py: python parallel_driver.py WHAT OUT [k=v ...].

WHAT: dambreak (trajectories after a number of steps), periodic (migration through periodic
faces), corners (halo copies against brute force), fail (a rank raises), gauges (pressure
gauges of the periodic box at its faces, OUT a JSON file; serial=1: one FluidSolver). Rank 0 writes OUT
(.npz) with the gathered state in global-id order and the per-rank statistics.
"""
from __future__ import annotations

import json
import sys
import time

import numpy as np
from mpi4py import MPI

from fluid.decomposition import Decomposition
from fluid.parallel import ParallelSolver, abort_on_error

comm = MPI.COMM_WORLD


def dam_break_solver(opts):
    from cases.scenes import get
    scene = get(opts.get("scene", "dam-break"))
    vals = {"dx": float(opts.get("dx", 0.05715 / 16 if "scene" not in opts else 0.05)), "t_end": 1.0}
    cfg = scene.resolve(vals)
    serial = scene.build(cfg).solver if opts.get("serial") else None
    if serial is None:
        import cases.fluid_model as fm
        orig = fm._distribute
        fm._distribute = lambda s, c: s  # build serially on every rank, distribute below
        try:
            serial = scene.build(cfg).solver
        finally:
            fm._distribute = orig
    kw = {"overlap": opts.get("overlap", "1") == "1", "canonical": opts.get("canonical", "1") == "1"}
    if "weight" in opts:
        kw["boundary_weight"] = float(opts["weight"])
    if "cuts" in opts:
        d = Decomposition(comm.size, serial.cfg.dim, "slabs", serial.cfg.periodic,
                          float(opts.get("threshold", 0.1)))
        kw["decomposition"] = d.set_cuts([float(c) for c in opts["cuts"].split(",")] if comm.size > 1 else [])
    else:
        kw["method"] = opts.get("method", "rcb")
        kw["threshold"] = float(opts.get("threshold", 0.1))
    return ParallelSolver.from_serial(serial, comm, **kw)


def periodic_solver(opts):
    """A periodic box (x and y periodic in 2D) with a random velocity field: rows cross the
    periodic faces and the subdomain boundaries all the time."""
    from fluid.particles import Kind, Particles
    from fluid.solver import FluidConfig
    dx = 0.01
    nx, ny = int(opts.get("nx", 24)), int(opts.get("ny", 20))
    Lx, Ly = nx * dx, ny * dx
    gx, gy = np.meshgrid((np.arange(nx) + 0.5) * dx, (np.arange(ny) + 0.5) * dx, indexing="ij")
    n = nx * ny
    P = Particles(n)
    P.x[:n, 0], P.x[:n, 1] = gx.ravel(), gy.ravel()
    P.x0[:n] = P.x[:n]
    rng = np.random.default_rng(3)
    P.v[:n, :2] = rng.normal(0.0, 0.5, (n, 2))
    P.kind[:n] = Kind.FLUID
    P.gid[:n] = np.arange(n)[::-1]  # gids not in row order
    P.rho[:n] = 1000.0
    P.m[:n] = 1000.0 * dx * dx
    cfg = FluidConfig(dim=2, dx=dx, g=0.0, c0=10.0, alpha=0.1, delta=0.1,
                      periodic=[(0, 0.0, Lx), (1, 0.0, Ly)], skin=float(opts.get("skin", 0.4)))
    gauges = None
    if "gauges" in opts:  # pressure gauges on and near the periodic faces and corners
        from fluid.gauges import Gauges, PressureGauge
        pts = [(0.0, 0.0), (0.0, 0.5 * Ly), (0.5 * Lx, 0.0), (0.99 * Lx, 0.5 * Ly), (0.5 * Lx, 0.5 * Ly)]
        gauges = Gauges(pressure=[PressureGauge(f"p{k}", (px, py, 0.0), radius=2.0 * cfg.h)
                                  for k, (px, py) in enumerate(pts)], h=cfg.h, dim=2)
    if opts.get("serial"):
        from fluid.solver import FluidSolver
        return FluidSolver(cfg, P, gauges=gauges)
    return ParallelSolver(cfg, P, comm=comm, replicated=True, method=opts.get("method", "rcb"),
                          threshold=float(opts.get("threshold", 0.1)), gauges=gauges)


def check_corners(S, out):
    """Every list of every rank against brute force over all particles with periodic images,
    and every ghost position against its source particle plus a periodic shift."""
    P, rc = S.P, S.search.rc
    n = P.n_local
    lists = {}
    for i in range(n):
        js = S.search.nbr[S.search.nbr_start[i]:S.search.nbr_start[i + 1]]
        lists[int(P.gid[i])] = sorted(int(P.gid[j]) for j in js)
    ghosts = (P.gid[n:P.n].copy(), P.x[n:P.n].copy())
    parts = comm.gather((lists, ghosts, P.gid[:n].copy(), P.x[:n].copy()), root=0)
    if comm.rank:
        return
    gid = np.concatenate([p[2] for p in parts])
    x = np.concatenate([p[3] for p in parts])
    order = np.argsort(gid)
    gid, x = gid[order], x[order]
    L = np.array([a[2] - a[1] for a in S.cfg.periodic] + [np.inf])
    bad_lists = 0
    lists = {}
    for p in parts:
        lists.update(p[0])
    for k in range(len(gid)):
        d = x - x[k]
        for a in range(2):
            d[:, a] -= L[a] * np.round(d[:, a] / L[a])
        near = np.nonzero(np.einsum("ij,ij->i", d, d) < rc * rc)[0]
        ref = sorted(int(gid[j]) for j in near if j != k)
        bad_lists += ref != lists[int(gid[k])]
    bad_ghosts = 0
    for p in parts:
        g, xg = p[1]
        d = xg - x[np.searchsorted(gid, g)]
        for a in range(2):
            d[:, a] -= L[a] * np.round(d[:, a] / L[a])
        bad_ghosts += int(np.sum(np.abs(d) > 1e-12))
    np.savez(out, bad_lists=bad_lists, bad_ghosts=bad_ghosts, n=len(gid),
             stats=np.array(json.dumps([S.stats()])), boxes=S.decomp.boxes)


def save(path, S, extra=None):
    st = S.state()
    stats = comm.gather(S.stats(), root=0)
    if comm.rank == 0:
        st = dict(st)
        st["stats"] = np.array(json.dumps(stats))
        st["info"] = np.array(json.dumps(extra or {}))
        np.savez(path, **st)


def main():
    what, out = sys.argv[1], sys.argv[2]
    opts = dict(a.split("=", 1) for a in sys.argv[3:])
    steps = int(opts.get("steps", 200))
    if what == "fail":
        S = periodic_solver(opts)
        for k in range(50):
            if comm.rank == int(opts.get("rank", 1)) and k == 3:
                raise RuntimeError(f"injected failure on rank {comm.rank} at step {S.steps}")
            S.step()
        return
    if what == "gauges":  # the periodic box's gauges after some steps (serial=1: FluidSolver)
        S = periodic_solver(dict(opts, gauges="1"))
        for _ in range(steps):
            S.step()
        g = S.sample_gauges()
        if comm.rank == 0:
            with open(out, "w") as f:
                json.dump(g, f)
        return
    S = dam_break_solver(opts) if what == "dambreak" else periodic_solver(opts)
    if "load" in opts:
        with np.load(opts["load"]) as f:
            S.load_state({k: f[k] for k in f.files})
    if what == "corners":
        for _ in range(steps):
            S.step()
        S._rebuild()
        check_corners(S, out)
        return
    n0, m0 = S.n_particles, S.mass()
    counts, masses = [], []
    t0 = time.perf_counter()
    restart_at = int(opts.get("restart_at", -1))
    for k in range(steps):
        if k == restart_at:
            st = S.state()  # as a run that writes a restart file (forces a rebuild)
            if "restart_file" in opts and comm.rank == 0:
                np.savez(opts["restart_file"], **st)
        S.step()
        if what == "periodic":
            counts.append(S.n_particles)
            masses.append(S.mass())
    wall = time.perf_counter() - t0
    info = {"n0": n0, "m0": m0, "counts": counts, "masses": masses, "wall": wall,
            "ekin": S.kinetic_energy(), "builds": S.search.builds, "cuts": S.decomp.cut.tolist(),
            "gauges": S.sample_gauges() if S.gauges is not None else {}}
    save(out, S, info)


if __name__ == "__main__":
    with abort_on_error(comm):
        main()
