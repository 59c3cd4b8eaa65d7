"""One compact table of a report's domain aggregates over seeds x tasks: mean [95% CI] and IQM [95% CI].

    python docs/results/summarise.py docs/results/cpu_study_2k/summary.csv [--variant final|best]
"""

from __future__ import annotations

import argparse

import pandas as pd


def aggregate_table(summary: pd.DataFrame, variant: str) -> str:
    rows = summary[(summary["level"] == "domain") & (summary["variant"] == variant)]
    agents = list(dict.fromkeys(rows["agent"]))
    lines = ["| domain | dataset | " + " | ".join(agents) + " |", "|---|---|" + "---:|" * len(agents)]
    for (domain, dataset), group in rows.groupby(["domain", "dataset"], sort=False):
        cells = []
        for agent in agents:
            hit = group[group["agent"] == agent]
            if hit.empty:
                cells.append("—")
                continue
            r = hit.iloc[0]
            cells.append(f"{r['mean']:.1f} [{r['mean_ci_low']:.1f}, {r['mean_ci_high']:.1f}] · IQM {r['iqm']:.1f} "
                         f"[{r['iqm_ci_low']:.1f}, {r['iqm_ci_high']:.1f}] (n={int(r['n_runs'])})")
        lines.append(f"| {domain} | {dataset} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("summary")
    parser.add_argument("--variant", default="final", choices=["final", "best"])
    args = parser.parse_args()
    print(aggregate_table(pd.read_csv(args.summary), args.variant))


if __name__ == "__main__":
    main()
