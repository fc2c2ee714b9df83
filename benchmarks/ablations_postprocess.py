"""What each post-processing stage of ``lvs6d predict`` contributes: the bundled model (or
``--checkpoint``) on one test split, with the defaults and with each stage switched off in turn.

    python benchmarks/ablations_postprocess.py --dataset DIR [--split test] [--work W]
        [--stages duplicates,box_refine,refine,naming,box_fit] [--out benchmarks/results/ablations_postprocess.json]

Each arm is ``lvs6d predict --dataset DIR --split S --set postprocess.STAGE=off`` (the defaults
for the arm ``all``) followed by ``lvs6d eval`` under both protocols: unipr (AP at IoU 0.5, APE,
ACD per Easy / Medium / Hard subset, category ignored) and lvs6d (overall AP25, AP50, APE, CD,
F@1cm, categories count, so an arm without naming scores 0 there). Predictions already in the
work folder are reused. Prints a Markdown table and writes the numbers as JSON.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

STAGES = ("duplicates", "box_refine", "refine", "free_space", "segments", "complete", "naming", "box_fit")
SUBSETS = ("easy", "medium", "hard")
OVERALL = ("AP25", "AP50", "APE_cm", "CD_m", "F@1cm")


def _lvs6d(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "lvs6d", *args], check=True, stdout=subprocess.DEVNULL)


def arm(name: str, a, work: Path) -> dict:
    """Predict and score one arm; returns {"unipr": {subset: metrics}, "lvs6d": overall metrics}."""
    out = work / name
    if not (out / "predictions.json").is_file():
        extra = [] if name == "all" else ["--set", f"postprocess.{name}=off"]
        extra += ["--checkpoint", a.checkpoint] if a.checkpoint else []
        _lvs6d("predict", "--dataset", a.dataset, "--split", a.split, "--out", str(out), "--overwrite",
               "--threads", str(a.threads), *extra)
    scores = {}
    for protocol in ("unipr", "lvs6d"):
        report = out / f"eval_{protocol}"
        _lvs6d("eval", a.dataset, "--predictions", str(out / "predictions.json"), "--split", a.split,
               "--protocol", protocol, "--out", str(report))
        method = json.loads(report.with_suffix(".json").read_text())["methods"][0]
        scores[protocol] = ({s: method["subsets"][s] for s in SUBSETS} if protocol == "unipr"
                            else {k: method["overall"].get(k) for k in OVERALL})
    return scores


def _f(v, digits: int = 3, scale: float = 1.0) -> str:
    return "-" if v is None else f"{v * scale:.{digits}f}"


def table(rows: dict[str, dict]) -> str:
    lines = ["| post-processing | unipr AP E / M / H | unipr APE cm E / M / H | unipr ACD E / M / H | "
             "lvs6d AP25 | AP50 | APE cm | CD mm | F@1cm |", "| --- " * 9 + "|"]
    for name, r in rows.items():
        u, v = r["unipr"], r["lvs6d"]

        def sub(key: str, digits: int) -> str:
            return " / ".join(_f(u[s].get(key), digits) for s in SUBSETS)
        label = "all (the defaults)" if name == "all" else f"`{name}=off`"
        lines.append(f"| {label} | {sub('AP', 2)} | {sub('APE_cm', 2)} | {sub('CD_x100', 0)} | {_f(v['AP25'])} | "
                     f"{_f(v['AP50'])} | {_f(v['APE_cm'], 2)} | {_f(v['CD_m'], 1, 1000.0)} | {_f(v['F@1cm'])} |")
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dataset", required=True, help="a rendered dataset with the split to score")
    p.add_argument("--split", default="test")
    p.add_argument("--checkpoint", default="", help="lvs6d predict --checkpoint (default: the bundled model)")
    p.add_argument("--work", default="/tmp/lvs6d-ablations-postprocess")
    p.add_argument("--stages", default=",".join(STAGES), help="comma-separated stages to switch off, one arm each")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--out", default=str(Path(__file__).parent / "results" / "ablations_postprocess.json"))
    a = p.parse_args()
    work = Path(a.work)
    rows = {name: arm(name, a, work) for name in ("all", *[s for s in a.stages.split(",") if s])}
    print(table(rows))
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps({"dataset": a.dataset, "split": a.split, "checkpoint": a.checkpoint or "bundled",
                                       "arms": rows}, indent=1) + "\n")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
