"""python -m fluid.bench: its JSON lines (the figures tracked over time) and its inputs."""
import json

import pytest

from fluid import bench


def test_bench_json_lines(capsys):
    assert bench.main(["--n2d", "400", "--n3d", "400", "--steps", "2"]) == 0
    lines = [json.loads(s) for s in capsys.readouterr().out.splitlines() if s.startswith("{")]
    assert [r["dim"] for r in lines] == [2, 3]
    for r in lines:
        assert set(r) == {"dim", "particles", "neighbours", "threads", "particle_steps_per_s",
                          "pair_interactions_per_s", "loops"}
        assert r["loops"] == "symmetric" and r["threads"] == 1
        assert r["pair_interactions_per_s"] > r["particle_steps_per_s"] > 0


@pytest.mark.parametrize("args, msg", [(["--threads", "0"], "--threads: value 0; allowed: 1 to"),
                                       (["--threads", "100000"], "--threads: value 100000; allowed: 1 to"),
                                       (["--steps", "0"], "--steps: value 0; allowed: >= 1")])
def test_bench_refuses_bad_arguments(args, msg, capsys):
    # (--threads beyond numba's pool stopped with a raw ValueError traceback; review helper)
    with pytest.raises(SystemExit) as e:
        bench.main(args)
    assert e.value.code == 2 and msg in capsys.readouterr().err
