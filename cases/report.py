"""Error against run time: a scene at several resolutions, one table and one log-log plot."""
from __future__ import annotations

from pathlib import Path

from . import output
from .runner import RunFailed, run


def report(scene, values=None, fixed=None, out: Path = Path("runs/report")) -> list[dict]:
    """Run ``scene`` once per value of its report parameter; print and plot every metric."""
    param = scene.report_param
    values = list(values or scene.report_values)
    if not values:
        raise ValueError(f"scene '{scene.name}' has no report values; pass --dx or --values")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for val in values:
        settings = dict(scene.report_overrides)
        settings.update(fixed or {})
        settings[param] = val
        tag = f"{param}_{val}"
        try:
            s = run(scene, settings, out / tag, quiet=True)
        except RunFailed as exc:
            print(f"{tag}: failed: {exc}")
            continue
        rows.append({"value": val, "particles": s["particles"], "elements": s["elements"],
                     "steps": s["steps"], "wall_s": s["wall_s"], **s["metrics"]})
        print(f"{tag}: done in {s['wall_s']:.1f} s", flush=True)
    if not rows:
        return rows
    metric_names = [k for k in rows[0] if k not in ("value", "particles", "elements", "steps", "wall_s")]
    head = [param, "particles", "elements", "steps", "wall_s"] + metric_names
    print("  ".join(f"{h:>14s}" for h in head))
    for r in rows:
        cells = [r["value"], r["particles"], r["elements"], r["steps"], r["wall_s"]] + [r[m] for m in metric_names]
        print("  ".join(f"{c:>14.4g}" if isinstance(c, float) else f"{c!s:>14s}" for c in cells))
    output.write_json(out / "report.json", {"scene": scene.name, "param": param, "rows": rows})
    _plot(scene, rows, metric_names, out / "report.png")
    print(f"report: {out.resolve()} (report.json, report.png)")
    return rows


def _plot(scene, rows, metric_names, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    errs = [m for m in metric_names if m.endswith("_error_rel") or m.endswith("_rel") or m.endswith("_dx")]
    if not errs:
        return
    fig, ax = plt.subplots(figsize=(6, 4.5))
    wall = [r["wall_s"] for r in rows]
    for m in errs:
        y = [max(abs(r[m]), 1e-16) for r in rows]
        ax.loglog(wall, y, "o-", label=m)
        for r, x_, y_ in zip(rows, wall, y):
            ax.annotate(f"{r['value']}", (x_, y_), fontsize=7, textcoords="offset points", xytext=(3, 3))
    ax.set_xlabel("wall time [s]")
    ax.set_ylabel("error")
    ax.set_title(f"{scene.name}: error against run time ({scene.report_param} labelled)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
