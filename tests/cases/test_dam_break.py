"""The dam-break front against Martin & Moyce's experiment (cases/scenes/dam_break.py)."""
import math

import numpy as np

from cases.runner import run
from cases.scenes import get
from cases.scenes.dam_break import MM_T, MM_Z


def test_front_follows_martin_and_moyce(tmp_path):
    a = 0.05715
    t3 = 3.0 / math.sqrt(2 * 9.81 / a)  # T = 3
    s = run(get("dam-break"), {"dx": str(a / 16), "t_end": str(1.02 * t3), "output_dt": "0",
                               "sample_dt": "0.001"}, tmp_path, quiet=True)
    m = s["metrics"]
    Z = [m[f"front_Z_at_T{k}"] for k in (1, 2, 3)]
    # a surge, moving forward, slower than the dry-bed shallow-water (Ritter) front
    # x = 2 sqrt(g 2a) t, i.e. Z = 1 + 2 T
    assert Z[0] < Z[1] < Z[2] and all(1.0 < z < 1.0 + 2 * T for z, T in zip(Z, (1, 2, 3)))
    # measured at a/16: 1.42 / 2.47 / 3.79 against 1.33 / 2.30 / 3.64 (the experiment starts
    # late: its membrane is lifted in a finite time)
    ref = np.interp([1.0, 2.0, 3.0], MM_T, MM_Z)
    assert m["front_error_rel"] == max(abs(np.array(Z) - ref) / ref)
    assert m["front_error_rel"] < 0.12


def test_dam_break_energy_never_grows():
    """Kinetic, potential and elastic energy of the water may only fall: fixed walls do no work
    and the viscosity dissipates. The elastic part, sum m e(rho) with e = int p/rho^2 drho of the
    Tait EOS over fluid and wall rows (the walls' densities act as springs), holds the
    hydrostatic start's compression and is freed as the column falls. Measured at a/16 up to
    T = 3: the sum never rises above its start; without the elastic part it rises by 1.4 % of
    the potential energy released, without the walls' part by 0.11 %."""
    from fluid.particles import Kind
    a = 0.05715
    sc = get("dam-break")
    cfg = sc.resolve({"dx": str(a / 16)})
    S = sc.build(cfg).solver
    P = S.P
    g = S.cfg.g

    fc = S.cfg
    B, rho0, gam = fc.rho0 * fc.c0**2 / fc.gamma, fc.rho0, fc.gamma

    def energy():
        n = P.n_local
        f = P.kind[:n] == Kind.FLUID
        m, rho = P.m[:n], P.rho[:n]  # the wall rows' densities are springs too
        e = B * ((rho ** (gam - 1) - rho0 ** (gam - 1)) / ((gam - 1) * rho0**gam) + 1 / rho - 1 / rho0)
        return S.kinetic_energy() + g * float((m[f] * P.x[:n, 1][f]).sum()) + float((m * e).sum())

    E0 = energy()
    E = [E0]
    t3 = 3.0 / math.sqrt(2 * 9.81 / a)
    while S.t < t3:
        S.step()
        E.append(energy())
    E = np.array(E)
    released = E0 - E.min()
    assert released > 1e-3  # J per metre: the column has fallen
    assert (E - E0).max() < 0.001 * released, ((E - E0).max(), released)


def test_front_band_holds_the_tip_of_a_wide_kernel(tmp_path):
    """With h = 2 dx the surge's tip rides about 2.5 dx above the floor (1.2 h, on the wall
    rows' repulsion), out of a band of two spacings: the front then lagged at Z = 1.04 for 3.4
    at T = 3 (front_error_rel 0.72, a/10). The band widens with h (dam_break.front_band); the
    front is then the tip of the water, within a cell of the largest x of any fluid row."""
    from fluid.particles import Kind
    from cases.scenes.dam_break import front_band
    a = 0.05715
    assert front_band(a / 10, 1.3) == 2 * a / 10  # the band at the default kernel
    t3 = 3.0 / math.sqrt(2 * 9.81 / a)
    sc = get("dam-break")
    cfg = sc.resolve({"dx": str(a / 10), "h_factor": "2.0"})
    model = sc.build(cfg)
    S = model.solver
    while S.t < t3:
        S.step()
    n = S.P.n_local
    x_tip = S.P.x[:n, 0][S.P.kind[:n] == Kind.FLUID].max()
    x_front = model.sample()["front.csv"]["x_front"]
    assert x_tip - x_front < a / 10, (x_tip, x_front)
    assert 3.0 < x_front / a < 1.0 + 2 * 3.0
