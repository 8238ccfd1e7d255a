"""For tests/coupling/test_mpi_scenes.py: python mpi_dt_estimate.py OUT_PREFIX. plate-hydrostatic
coupled at every structure step (subcycle = false: the structure's stable step is the smaller
limit); each rank writes OUT_PREFIX.RANK: the sum of the estimated steps (model.dt before each
step) and of the steps taken (a file: the launcher's forwarded stdout lost a rank's line)."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from cases.scenes import get  # noqa: E402
from fluid.parallel import default_comm  # noqa: E402

sc = get("plate-hydrostatic")
m = sc.build(sc.resolve({"dx": 0.1, "Hw": 1.0, "n_elements": 6, "subcycle": False, "output_dt": 0.0}))
comm = default_comm()
est = taken = 0.0
for _ in range(100):
    est += m.dt
    m.step()
    taken += m.c.last_dt
Path(f"{sys.argv[1]}.{comm.rank if comm else 0}").write_text(f"{m.c.F is not None} {est!r} {taken!r}\n")
m.c.finalize()
