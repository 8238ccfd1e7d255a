"""Error against run time: a scene at several resolutions, one table and one log-log plot.

A scene may name start variants, ``report_variants = {"ramp": {}, "developed": {"developed":
True}}`` (name -> parameter settings): each report value is then run once per variant, the
table gets a ``variant`` column and the plot one line style per variant. A ``--set`` of a
parameter that a variant sets overrides it, so that variant collapses onto the others and is
run once, named after what is run (``--set developed=true`` runs the developed start only,
named "developed"; a value no variant has names it, e.g. "c0=30"). Every value and setting is
parsed and checked before the first run.

Each run goes to ``OUT/[VARIANT_]PARAM_VALUE``. A folder that already holds a finished run
(summary.json) of the same scene with the same resolved parameters, output-only settings
(``OUTPUT_ONLY``: frame, restart and progress intervals) aside, is reused instead of run again:
an interrupted report resumes where it stopped, and a long run made with ``cases run`` can be
moved into the report's folder. The code is compared too (the summary's ``code`` digest,
cases/provenance.py): a run made by other code, or by a version that did not record one, is
run again. ``rerun=True`` (``--rerun``) runs everything again regardless. Before the first run
that is timed, a few untimed steps of the cheapest one (``_warm_up``) pay numba's first-use cost.

A run that goes unstable, or that its build refuses (the memory check), gives no row: the
others still make the table, and after it the report names each such run, its status
("unstable", "refused") and its message; report.json lists them under ``failed``.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

from . import output
from .provenance import code_digest
from .runner import RunFailed, _digits, make_folder, run
from .scene import OUTPUT_ONLY, ConfigError

FIXED_COLUMNS = ("variant", "value", "particles", "elements", "steps", "wall_s")


def _variants(scene, fixed: dict) -> list[tuple[str, dict]]:
    """(name, settings) of each start variant of the scene that the fixed settings leave distinct.

    A variant whose settings the fixed ones override is named after what is run: the variant
    the fixed value agrees with (``--set developed=true``: "developed"), else the fixed setting
    itself ("c0=30"; "NAME+c0=30" where the variant keeps settings of its own)."""
    variants = dict(getattr(scene, "report_variants", None) or {"": {}})
    allp = scene.all_params()

    def typed(k, v):
        p = allp.get(k)
        if p is None:  # an unknown parameter: scene.resolve names it
            return v
        return p.parse(v) if isinstance(v, str) else p.check(v)

    chosen, order = {}, []
    for name, settings in variants.items():
        eff = {k: v for k, v in settings.items() if k not in fixed}
        conflict = [k for k, v in settings.items() if k in fixed and typed(k, v) != typed(k, fixed[k])]
        if conflict:
            setby = "+".join(f"{k}={fixed[k]}" for k in conflict)
            name = f"{name}+{setby}" if eff else setby
        key = tuple(sorted((k, str(v)) for k, v in eff.items()))
        if key not in chosen:
            order.append(key)
            chosen[key] = (bool(conflict), name, eff)
        elif chosen[key][0] and not conflict:  # the variant that agrees with the fixed settings
            chosen[key] = (False, name, eff)
    return [(chosen[k][1], chosen[k][2]) for k in order]


def _finished(scene, settings: dict, folder: Path) -> dict | None:
    """The summary of a completed run in ``folder`` by this code with the parameters
    ``settings`` resolve to (output-only ones aside), or None. The summary's own parameters are
    compared (config.json is written when a run starts, so it may belong to a later run that
    did not finish)."""
    try:
        summary = json.loads((folder / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    if summary.get("code") != code_digest():
        if summary.get("status") == "completed":
            print(f"{folder}: made by other code (digest {summary.get('code')}, now "
                  f"{code_digest()}): running it again", flush=True)
        return None
    have = summary.get("parameters", {})
    want = json.loads(json.dumps(scene.resolve(settings), default=output._jsonable))  # as stored
    if summary.get("scene") != scene.name or summary.get("status") != "completed" or set(have) != set(want):
        return None
    same = all(have[k] == want[k] for k in want if k not in OUTPUT_ONLY)
    return summary if same and "metrics" in summary else None


def report(scene, values=None, fixed=None, out: Path = Path("runs/report"),
           rerun: bool = False, failed: list | None = None) -> list[dict]:
    """Run ``scene`` once per value of its report parameter (and per start variant, if the
    scene has any); print one table and plot every metric against wall time. ``failed``, if
    given, receives the records of the runs that gave no row (as report.json's "failed")."""
    param = scene.report_param
    allp = scene.all_params()
    if param not in allp:
        raise ConfigError(f"scene '{scene.name}' reports over '{param}', which is not one of its parameters")
    values = list(scene.report_values if values is None else values)
    if not values:
        raise ConfigError(f"scene '{scene.name}' has no report values; pass --dx or --values")
    values = [allp[param].parse(v) if isinstance(v, str) else allp[param].check(v) for v in values]
    twice = sorted({v for v in values if values.count(v) > 1}, key=values.index)
    if twice:  # one folder per value: the repeat reuses the first run, a copy passing for a second timing
        raise ConfigError(f"parameter '{param}': value {twice[0]!r} is given {values.count(twice[0])} times; "
                          f"allowed: each value once")
    fixed = dict(fixed or {})
    if param in fixed:
        raise ConfigError(f"report varies '{param}': give its values with --dx/--values, not --set")
    out = Path(out)
    variants = _variants(scene, fixed)
    plan = []  # every setting resolved before the first run: a bad one stops before any work
    for vname, vset in variants:
        for val in values:
            settings = dict(scene.report_overrides)
            settings.update(vset)
            settings.update(fixed)
            settings[param] = val
            cfg = scene.resolve(settings)
            short = scene.metrics_from(cfg)
            if cfg["t_end"] < short:
                raise ConfigError(f"parameter 't_end': value {cfg['t_end']!r} s ends before {_digits(short, cfg['t_end'])} s, "
                                  f"where the metrics' window of scene '{scene.name}' has enough data "
                                  f"({vname + ', ' if vname else ''}{param} = {val!r}); allowed: "
                                  f"t_end >= {short:.6g}")
            tag = f"{vname}_{param}_{val}" if vname else f"{param}_{val}"
            plan.append((vname, val, settings, tag))
    make_folder(out)
    rows = []
    failed = [] if failed is None else failed  # the runs that are not in the table, and why
    total = len(plan)
    warm = False
    for k, (vname, val, settings, tag) in enumerate(plan, 1):
        s = None if rerun else _finished(scene, settings, out / tag)
        if s is not None:
            print(f"{tag}: reused the finished run in {out / tag}", flush=True)
        else:
            if not warm:
                _warm_up(scene, plan, param, out)
                warm = True
            print(f"{tag}: running ({k} of {total}; progress on stderr)", flush=True)
            try:
                s = run(scene, settings, out / tag)
            except RunFailed as exc:
                print(f"{tag}: failed: {exc}", flush=True)
                failed.append(_failure(vname, val, tag, _status(out / tag, "failed"), exc))
                continue
            except ConfigError as exc:  # refused at its build (memory, a set-up the checks let
                # through, its folder): the other runs still make the report
                print(f"{tag}: refused: {exc}", flush=True)
                failed.append(_failure(vname, val, tag, "refused", exc))
                continue
            print(f"{tag}: done in {s['wall_s']:.1f} s", flush=True)
        metrics = {m: (math.nan if v is None else v) for m, v in s["metrics"].items()}  # null in JSON
        rows.append({"variant": vname or "-", "value": val, "particles": s["particles"],
                     "elements": s["elements"], "steps": s["steps"], "wall_s": s["wall_s"], **metrics})
    if not rows:  # an earlier report's files would pass for this one's
        for name in ("report.json", "report.png"):
            (out / name).unlink(missing_ok=True)
        return rows
    metric_names = [k for k in rows[0] if k not in FIXED_COLUMNS]
    for r in rows[1:]:
        metric_names += [k for k in r if k not in FIXED_COLUMNS and k not in metric_names]
    print(format_table(rows, param, metric_names))
    for f in failed:
        print(f"not in the table: {f['tag']} ({f['status']}): {f['message']}")
    output.write_json(out / "report.json", {"scene": scene.name, "param": param, "rows": rows,
                                            "failed": failed})
    written = ["report.json"]
    if _plot(scene, rows, metric_names, out / "report.png"):
        written.append("report.png")
    else:
        (out / "report.png").unlink(missing_ok=True)  # an earlier report's plot is not this one
    print(f"report: {out.resolve()} ({', '.join(written)})")
    return rows


def _failure(vname: str, val, tag: str, status: str, exc: BaseException) -> dict:
    """The report's record of a run that gave no row."""
    return {"variant": vname or "-", "value": val, "tag": tag, "status": status, "message": str(exc)}


def _status(folder: Path, default: str) -> str:
    """The status a run's summary in ``folder`` records ("unstable"), else ``default``."""
    try:
        return str(json.loads((folder / "summary.json").read_text())["status"])
    except (OSError, ValueError, KeyError, TypeError):
        return default


WARM_UP = ".warm-up"


def _warm_up(scene, plan, param: str, out: Path) -> None:
    """A few steps of the cheapest planned run (largest dx, else smallest value) before the
    first timed one, in a scratch folder that is removed: the first use of each numba kernel
    in a process compiles it (or loads it from numba's cache), seconds to tens of seconds
    that would otherwise count in the first run's wall_s and bend the error-time plot."""
    import shutil
    vals = [v for _, v, _, _ in plan]
    cheapest = max(vals) if param == "dx" else min(vals)
    settings = next(st for _, v, st, _ in plan if v == cheapest)
    folder = out / WARM_UP
    try:
        run(scene, {**settings, "max_steps": 3, "output_dt": 0.0, "restart_dt": 0.0, "progress_s": 0.0},
            folder, quiet=True)
    except Exception:  # noqa: BLE001 - a failing setting fails again, with its message, when timed
        pass
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def format_table(rows, param: str, metric_names) -> str:
    """One line per run: variant, report value, count, steps, wall time, then every metric."""
    head = ["variant", param, "particles", "elements", "steps", "wall_s"] + list(metric_names)
    width = [max(14, len(h)) for h in head]  # a long metric name keeps its column aligned
    lines = ["  ".join(f"{h:>{n}s}" for h, n in zip(head, width))]
    for r in rows:
        cells = [r["variant"], r["value"], r["particles"], r["elements"], r["steps"], r["wall_s"]]
        cells += [r.get(m, float("nan")) for m in metric_names]
        lines.append("  ".join(f"{c:>{n}.4g}" if isinstance(c, float) else f"{c!s:>{n}s}"
                               for c, n in zip(cells, width)))
    return "\n".join(lines)


def _plot(scene, rows, metric_names, path: Path) -> bool:
    """Plot every error metric against wall time into ``path``; False (nothing written) when
    no metric is an error metric."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    errs = [m for m in metric_names if m.endswith("_error_rel") or m.endswith("_rel") or m.endswith("_dx")]
    if not errs:
        return False
    variants = list(dict.fromkeys(r["variant"] for r in rows))
    styles = ["o-", "s--", "^:", "d-."]
    fig, ax = plt.subplots(figsize=(7, 5) if len(variants) > 1 else (6, 4.5))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for im, m in enumerate(errs):
        for iv, v in enumerate(variants):
            rv = [r for r in rows if r["variant"] == v and m in r and math.isfinite(r[m])]
            if not rv:
                continue
            wall = [r["wall_s"] for r in rv]
            y = [max(abs(r[m]), 1e-16) for r in rv]
            label = m if len(variants) == 1 else f"{m} ({v})"
            ax.loglog(wall, y, styles[iv % len(styles)], color=colours[im % len(colours)],
                      label=label if iv == 0 or len(errs) <= 6 else None)
            for r, x_, y_ in zip(rv, wall, y):
                ax.annotate(f"{r['value']}", (x_, y_), fontsize=7, textcoords="offset points", xytext=(3, 3))
    ax.set_xlabel("wall time [s]")
    ax.set_ylabel("error")
    title = f"{scene.name}: error against run time ({scene.report_param} labelled)"
    if len(variants) > 1:
        title += "\n" + ", ".join(f"{v}: {styles[i % len(styles)]}" for i, v in enumerate(variants))
    ax.set_title(title, fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=6, ncol=2 if len(errs) * len(variants) > 8 else 1)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True
