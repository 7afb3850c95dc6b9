"""The tour's self-contained HTML report: embedded PNGs, measured tables, highlighted programs."""

from __future__ import annotations

import base64
import html
from pathlib import Path
from typing import Any

from inspectlang.fileio import write_atomic
from inspectlang.words import plural

NONE = "–"  # a table cell with no value

STYLE = """
body { font-family: system-ui, sans-serif; max-width: 980px; margin: 2em auto; padding: 0 1em;
       color: #222; line-height: 1.45; }
h1 { margin-bottom: 0.2em; } h2 { border-bottom: 1px solid #ddd; padding-bottom: 0.2em; margin-top: 1.6em; }
table { border-collapse: collapse; margin: 0.8em 0; } td, th { border: 1px solid #ccc; padding: 4px 10px; }
th { background: #f3f3f3; } img { max-width: 100%; border: 1px solid #eee; }
pre { background: #f7f7f2; padding: 0.8em; overflow-x: auto; } .muted { color: #777; }
.figs { display: flex; flex-wrap: wrap; gap: 1em; } .figs figure { flex: 1 1 420px; margin: 0; }
"""


def write_report(out: Path, summary: dict[str, Any]) -> Path:
    """Write ``out/report.html`` from the tour summary and the figures its stages wrote."""
    out = Path(out)
    stages = summary["stages"]
    sections = [
        _demos(out, stages.get("demos")),
        _inference(out, stages.get("infer")),
        _induction(stages.get("induce")),
        _checking(out, stages.get("check")),
        _training(stages.get("train")),
        _running(out, stages.get("run")),
        _explaining(out, stages.get("explain")),
        _timings(summary),
    ]
    body = "\n".join(s for s in sections if s)
    page = (f"<!doctype html><html><head><meta charset='utf-8'><title>inspectlang tour</title>"
            f"<style>{STYLE}{_pygments_css()}</style></head><body>"
            f"<h1>inspectlang tour</h1><p class='muted'>inspectlang {html.escape(summary['version'])}; "
            f"every number below was measured by the tour{_measured(summary)}.</p>{body}</body></html>")
    path = out / "report.html"
    write_atomic(path, page)
    return path


# ---- sections -----------------------------------------------------------------------------


def _demos(out: Path, s) -> str:
    if not s:
        return ""
    rows = [[d["file"], d["rig"], d["seconds"], d["steps"], d["collisions"]] for d in s["demos"]]
    return (f"<h2>1. Demonstrations</h2><p>Route: <code>{html.escape(s['route'])}</code>, driven by the "
            f"seeded scripted operator.</p>"
            + _table(["file", "rig", "seconds", "steps (10 Hz)", "collisions"], rows)
            + _figure(out / "demos" / s["picture"], "The first demonstration, coloured by time."))


def _inference(out: Path, s) -> str:
    if not s:
        return ""
    rows = [[method, f"{s[method]['exact_match']:.0%}", f"{s[method]['mean_edit_distance']:.2f}",
             len(s[method]["goals"]), sum(g["kind"] == "visiting" for g in s[method]["goals"].values())]
            for method in ("ours", "baseline")]
    sequences = "".join(f"<li><code>{html.escape(' '.join(seq))}</code></li>"
                        for seq in s["ours"]["sequences"])
    return ("<h2>2. Goal inference</h2>"
            + _table(["method", "sequence exact match", "mean edit distance", "goals", "visiting"], rows)
            + f"<p>Inferred goal sequences (ours):</p><ul>{sequences}</ul>"
            + "<div class='figs'>"
            + _figure(out / "infer" / "inference_ours.png", "Ours: visiting goals red, transit white; N_eff with peaks.")
            + _figure(out / "infer" / "inference_baseline.png", "Baseline (Burke 2019).")
            + "</div>")


def _induction(s) -> str:
    if not s:
        return ""
    noise = (f"<p>Treated as noise: {html.escape(', '.join(s['noise']))}</p>" if s["noise"] else "")
    return (f"<h2>3. The induced program</h2><p>Size {s['size']} against {s['flat_size']} for the flat "
            f"sequence.</p>{noise}{_program(s['program'])}")


def _checking(out: Path, s) -> str:
    if not s:
        return ""
    parts = ["<h2>4. Checking programs against the library</h2>"
             "<p>The program checked and run from here on is <code>timer_patrol.insp</code>, the "
             "paper's Listing 2, written by hand from the program induced from the patrol (it "
             "ships in <code>stdlib/programs</code>). Before anything runs, the checker tells "
             "whether every controller a program may need was seen in the demonstrations.</p>"]
    for name, title in (("synthesised", "Listing 2 (timer_patrol.insp)"),
                        ("broken", "A deliberately broken variant (broken.insp)")):
        entry = s[name]
        verdict = ("accepted" if entry["errors"] == 0
                   else f"rejected ({plural(entry['errors'], 'error')})")
        parts.append(f"<h3>{title}: {verdict}</h3>{_program(entry['program'])}")
        if entry["diagnostics"]:
            parts.append("<pre>" + html.escape("\n".join(entry["diagnostics"])) + "</pre>")
    parts.append(_figure(out / "check" / "graph.png", "Transitions seen in the demonstrations, "
                         "Listing 2 overlaid."))
    return "".join(parts)


def _training(s) -> str:
    if not s or not s["transitions"]:
        return ""
    if s.get("shared"):
        return _shared_training(s)
    keys = [k for k in s["transitions"][0] if k != "transition"]
    rows = [[" → ".join(t["transition"])] + [_fmt(t[k]) for k in keys] for t in s["transitions"]]
    return (f"<h2>5. Behaviour models</h2><p>{plural(len(rows), 'model')} trained in {s['seconds']} s.</p>"
            + _table(["transition"] + keys, rows))


def _shared_training(s) -> str:
    shared, served = s["shared"], [" → ".join(t["transition"]) for t in s["transitions"]]
    pairs = shared["pairs"]
    prior = (f" It started from the pretrained prior <code>{html.escape(shared['prior'])}</code>, "
             "itself trained on layouts generated from the training rigs (simulator data)."
             if shared.get("prior") else "")
    if shared.get("kept_prior"):  # 0 without a prior
        prior += (f" {shared['kept_prior']:.0%} of the weights written are the prior's and the "
                  "rest the fine-tuned ones (WiSE-FT, <code>train --keep-prior</code>: fine-tuned "
                  "alone, the models completed fewer runs on held-out decks, as "
                  "docs/benchmarks.md measures).")
    error = shared.get("val_error_m") or {}
    rows = [[name, count, "yes" if name != "demonstrations" else "no"] for name, count in pairs.items()]
    rounds = "; ".join(", ".join(f"{k} {v}" for k, v in r.items()) for r in shared.get("dagger") or [])
    return (f"<h2>5. Behaviour models</h2><p>One robot-centred network, conditioned on the goal, "
            f"serves all {len(served)} transitions ({html.escape(', '.join(served))}); trained in "
            f"{s['seconds']} s.{prior} Pairs by source:</p>"
            + _table(["source", "pairs", "simulator data"], rows)
            + (f"<p>DAgger episodes (the model driving, the scripted operator labelling): "
               f"{html.escape(rounds)}.</p>" if rounds else "")
            + (f"<p>Held-out validation error at 5 s: {error['50']:.2f} m.</p>" if "50" in error else ""))


def _running(out: Path, s) -> str:
    if not s:
        return ""
    rows = [[c, "yes" if s[c]["completed"] else "no", s[c]["collisions"], s[c]["seconds"],
             " ".join(s[c]["arrivals"]), s[c]["fault"] or ""] for c in ("mpc", "proportional")]
    return (f"<h2>6. Listing 2 on the held-out deck <code>{html.escape(s['rig'])}</code></h2>"
            + _table(["controller", "completed", "collisions", "seconds", "arrivals", "fault"], rows)
            + _figure(out / "run" / "runs.png", "MPC with the learned behaviour model (red) "
                      "against the proportional baseline (blue).")
            + _figure(out / "run" / "mpc.png", "The MPC run in the paper's style: the model's predicted "
                      "positions in yellow, the actual path in red, and every 5 s the planner's sampled "
                      "rollouts (faint) and its chosen plan (green)."))


def _explaining(out: Path, s) -> str:
    if not s:
        return ""
    rows = [[o["id"], o["cls"], f"{o['heat']:.2f}", f"{o['distance']:.1f}", f"{o['bearing']:.0f}"]
            for o in s.get("salient", [])]
    figures = "".join(_figure(out / "explain" / name, caption) for name, caption in s.get("figures", []))
    return (f"<h2>7. Explaining one decision</h2><p>{html.escape(s.get('text', ''))}</p>"
            + (_table(["object", "class", "heat", "distance (m)", "bearing (°)"], rows) if rows else "")
            + figures)


def _timings(summary) -> str:
    elsewhere = summary.get("measured_on") or {}
    rows = [[name, _state(summary["cached"][name], seconds, elsewhere.get(name)), seconds]
            for name, seconds in summary["seconds"].items()]
    where = (f"<p>Measured on {html.escape(summary['machine'])}.</p>" if summary.get("machine")
             else "")
    return ("<h2>Stages</h2>" + where + _table(["stage", "state", "seconds"], rows)
            + ("<p class='muted'>A cached stage was not run again: its seconds are those measured "
               "when it ran.</p>" if any(summary["cached"].values()) else ""))


def _state(cached: bool, seconds, machine: str | None) -> str:
    if not cached:
        return "ran"
    if seconds is None:
        return "cached (its time was not recorded)"
    return "cached" + (f" (measured on {machine})" if machine else " (time measured when it ran)")


def _measured(summary) -> str:
    machine = summary.get("machine")
    if not machine:
        return ""
    if summary.get("measured_on"):
        return ", on the machines listed under Stages"
    return f", on {html.escape(machine)}"


# ---- pieces -------------------------------------------------------------------------------


def _table(header: list[str], rows: list[list[Any]]) -> str:
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(NONE if c is None else str(c))}</td>"
                                    for c in row) + "</tr>"
                   for row in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _figure(path: Path, caption: str) -> str:
    if not path.is_file():
        return ""
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return (f"<figure><img alt='{html.escape(caption)}' src='data:image/png;base64,{data}'>"
            f"<figcaption class='muted'>{html.escape(caption)}</figcaption></figure>")


def _program(text: str) -> str:
    from pygments import highlight
    from pygments.formatters import HtmlFormatter

    from inspectlang.language.highlight import InspLexer

    return highlight(text, InspLexer(), HtmlFormatter(cssclass="insp"))


def _pygments_css() -> str:
    from pygments.formatters import HtmlFormatter

    return HtmlFormatter(cssclass="insp").get_style_defs(".insp")


def _fmt(value) -> str:
    if value is None:
        return NONE
    return f"{value:.4g}" if isinstance(value, float) else str(value)
