"""Text reports that the command line prints (the files hold the same in JSON and CSV)."""
from __future__ import annotations

from typing import Any, Mapping


def tune_text(result: Any, report: Mapping[str, Any]) -> str:
    """The table of a tuning's array runs, its best levels and gains, and its confirmation
    (``result``: a :class:`auv_cosim.studies.tune.TuneResult`, ``report`` its dict)."""
    names = [f.name for f in result.factors]
    several = len(result.scenarios) > 1
    lines = [f"{result.array} on {', '.join(result.scenarios)}; levels: {result.levels_from}",
             f"response: {report['response']}" + (" (geometric mean over the scenarios)" if several else "")]
    head = "run " + " ".join(f"{n:>8s}" for n in names)
    if several:
        head += "".join(f" {s[:12]:>12s}" for s in result.scenarios)
    lines.append(head + "     response   S/N dB")
    for row in result.table():
        line = f"{row['run']:3d} " + " ".join(f"{row[n]:8.4g}" for n in names)
        if several:
            line += "".join(f" {row[f'response {s}']:12.1f}" for s in result.scenarios)
        lines.append(line + f" {row['response']:12.1f} {row['SN_dB']:8.2f}" + ("  (failed)" if row["failure"] else ""))
    lines.append("best levels: " + ", ".join(f"{n} = {result.best_values[n]:.4g} (level {result.analysis.best_levels[n]})"
                                             for n in names))
    lines.append("best gains: " + ", ".join(f"{p} = {v:.6g}" for p, v in result.best_parameters.items()))
    best = report["best_array_run"]
    doubtful = " (not meaningful, see the warnings)" if any("prediction" in w for w in result.warnings) else ""
    confirmed = ("interrupted, no result" if result.confirmation_response is None
                 else f"response {result.confirmation_response:.1f}")
    lines.append(f"confirmation run: {confirmed}; additive prediction {result.predicted_response:.4g}{doubtful}; "
                 f"best array run {best['run']}: response {best['response']:.1f}")
    for name, c in (report.get("confirmation") or {}).get("per_scenario", {}).items():
        verdict = "clean" if c["clean"] else ("not clean: " + "; ".join(c["clean_reasons"] or []))
        lines.append(f"  {name}: response {c['response']:.1f}, within Table 2: "
                     f"{'yes' if c['within_limits'] else 'no'}, {verdict}")
    if report["confirmation_worse_than_best_run"]:
        lines.append(f"the confirmation is worse than array run {best['run']} (interactions): its levels are "
                     + ", ".join(f"{k} {v}" for k, v in best["levels"].items()))
    return "\n".join(lines)


__all__ = ["tune_text"]
