"""Run a small coupled scene (plate-hydrostatic, coarse) for a few steps with whatever
transport the start gives (one process: in-memory; mpiexec -n 2: MPI, one fluid rank;
mpiexec -n 3: two fluid ranks, the fluid decomposed) and save from the first fluid rank:
the trajectory (interface node positions per step, particle positions by gid at the end)
and a contact check: at the end the contact hook runs once more on every fluid rank (owned
rows only) and the first fluid rank recomputes it serially over all gathered particles, so
the test can see that every particle got its contact force exactly once.
Usage: python tests/coupling/mpi_trajectory.py OUT.npz STEPS [replicated]
(replicated: every fluid rank holds the whole fluid, Coupled(decompose=False))"""
import copy
import sys

import numpy as np

from cases.scenes.plate_hydrostatic import PlateHydrostatic


def contact_check(c):
    """Collective over the fluid ranks: this rank's owned-row contact and the serial recompute
    on the first fluid rank (dict there, None elsewhere)."""
    S, F = c.fluid_solver, c.F
    F.hook(S)                                     # contact of the owned rows now (counters reduced)
    P = S.P
    n = P.n_local
    lo, hi = F.rows(n)
    in_contact = int(np.count_nonzero(np.any(F.a_c[lo:hi] != 0.0, axis=1)))  # this rank's rows only
    local = (P.gid[lo:hi].copy(), F.a_c[lo:hi].copy(), F.f_part.copy(), in_contact)
    comm = getattr(c.tr, "fluid_comm", None)
    parts = comm.gather(local, root=0) if comm is not None and c.tr.n_fluid > 1 else [local]
    Q = c.gathered_fluid()
    if Q is None:
        return None
    gid = np.concatenate([p[0] for p in parts])
    ac = np.concatenate([p[1] for p in parts])
    order = np.argsort(gid)
    # the serial contact of every particle, on a copy of the contact (same faces and nodes)
    C = copy.deepcopy(F.contact)
    C.crossings = 0
    m = Q.n_local
    ac_ser = np.zeros((m, 3))
    f_ser = np.zeros_like(F.f_part)
    C.compute(Q, F.xn, F.vn, ac_ser, f_ser, (0, m), 0.0, check=False, k_nodes=np.zeros((len(F.xn), 12)))
    qo = np.argsort(Q.gid[:m])
    halo = getattr(getattr(S, "search", None), "halo", None)
    return dict(c_gid=gid[order], c_ac=ac[order], c_ac_serial=ac_ser[qo], c_gid_serial=Q.gid[:m][qo],
                c_f=sum(p[2] for p in parts), c_f_serial=f_ser, c_contacts=F.contact.stats[0],
                c_contacts_serial=C.stats[0], c_contacts_rank=np.array([p[3] for p in parts]),
                c_n_halo=(halo.n_halo if halo is not None else 0))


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
    if c.F is None:
        return
    e = c.energies()
    n_particles = c.n_particles
    chk = contact_check(c)
    Q = c.gathered_fluid()
    if chk is None:
        return
    n = Q.n_local
    order = np.argsort(Q.gid[:n])
    np.savez(out, nodes=np.array(traj), x=Q.x[:n][order], v=Q.v[:n][order], gid=Q.gid[:n][order], t=c.t,
             ranks=c.tr.ranks, fluid_ranks=c.tr.n_fluid, decomposed=c.F.decomposed,
             share=c.coupling_share(), n_particles=n_particles, e_fluid_kinetic=e["fluid_kinetic"], **chk)


if __name__ == "__main__":
    if len(sys.argv) > 1:
        if "replicated" in sys.argv[3:]:
            from coupling.coupled import Coupled
            Coupled.decompose_default = False
        from fluid.parallel import abort_on_error, default_comm
        comm = default_comm()
        if comm is None:
            main(sys.argv[1], int(sys.argv[2]))
        else:
            with abort_on_error(comm):
                main(sys.argv[1], int(sys.argv[2]))
