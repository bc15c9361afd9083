"""The scorecard as Markdown: one table per task, laws grouped by tuning protocol."""

from __future__ import annotations

from typing import Any


def _f(x: Any, digits: int = 3) -> str:
    if x is None:
        return "–"
    if isinstance(x, float):
        return f"{x:.{digits}g}"
    return str(x)


def markdown(card: dict[str, Any]) -> str:
    """``scorecard.md``: the definitions, a table per task, the skipped pairs."""
    sizes = sorted(set(card.get("family_plants", {}).values()))
    plants = f", {'/'.join(map(str, sizes))} plants per family task" if sizes else ""
    out = [
        f"# Scorecard {card['suite']} ({card['size']} suite{plants}, seed {card['seed']})",
        "",
        *(f"- **{k}**: {v}" for k, v in card["definitions"].items()),
        "",
    ]
    for task in card["tasks"]:
        rows = [r for r in card["rows"] if r["task"] == task["name"]]
        if not rows:
            continue
        out += [f"## {task['name']}: {task['what']}", ""]
        unit = rows[0]["error"]
        link = "link_error_p90_deg" in rows[0]
        out.append(
            f"| tuning | law | n | pass | p50 / p90 {unit} |"
            + (" link p90 [deg] |" if link else "")
            + " funnel left | peak input | energy | chatter |"
        )
        out.append("|---" * (9 + link) + "|")
        for r in rows:
            out.append(
                f"| {r['tuning']} | {r['law']} | {r['n']} | {100 * r['pass_rate']:.0f} % | "
                f"{_f(r['error_p50'])} / {_f(r['error_p90'])} |"
                + (f" {_f(r['link_error_p90_deg'])} |" if link else "")
                + f" {_f(r['funnel_violation_rate'])} | {_f(r['peak_input_max'])} | "
                f"{_f(r['energy_p50'])} | {_f(r['chatter_p50'])} |"
            )
        out.append("")
    other = [s for s in card["skipped"] if " plant, task " not in s["why"]]
    if card["skipped"]:
        out += ["## Skipped", ""]
        out += [f"- {s['task']} × {s['law']}: {s['why']}" for s in other]
        if len(other) < len(card["skipped"]):
            out.append("- every law on the tasks of another plant kind (listed in scorecard.json)")
        out.append("")
    return "\n".join(out)
