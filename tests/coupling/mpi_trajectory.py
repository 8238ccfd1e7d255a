"""Run a small coupled scene (plate-hydrostatic, coarse) for a few steps with whatever
transport the start gives (one process: in-memory; mpiexec -n 2/3: MPI) and save the
trajectory (interface node positions per step, particle positions by gid at the end) from
the first fluid rank. Usage: python tests/coupling/mpi_trajectory.py OUT.npz STEPS"""
import sys

import numpy as np

from cases.scenes.plate_hydrostatic import PlateHydrostatic


def main(out, steps):
    sc = PlateHydrostatic()
    cfg = sc.resolve({"dx": 0.1, "Hw": 1.0, "n_elements": 6, "rotary_scale": 100.0, "zeta": 0.0})
    model = sc.build(cfg)
    c = model.c
    traj = []
    for _ in range(steps):
        model.step()
        if c.F is not None:
            traj.append(c.interface_positions()[:, :2].copy())
    if c.tr.is_root:
        P = c.fluid_solver.P
        n = P.n_local
        order = np.argsort(P.gid[:n])
        np.savez(out, nodes=np.array(traj), x=P.x[:n][order], v=P.v[:n][order], t=c.t,
                 ranks=c.tr.ranks, share=c.coupling_share())


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]))
