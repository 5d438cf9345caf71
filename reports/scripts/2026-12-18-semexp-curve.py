"""SemExp's training curve from its TensorBoard events and val.jsonl (data/runs/semexp/): rollout
reward, success and SPL against frames (a running mean over 20 rollouts), and the validations.

    python reports/scripts/2026-12-18-semexp-curve.py [--run data/runs/semexp] [--out reports/figures/2026-12-18-semexp-curve.png]

A resumed run appends a new events file; the points a stopped run logged after the checkpoint
that the next one resumed from are dropped (their frames were done again).
"""

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator  # noqa: E402

TAGS = ("rollout/ep_rew_mean", "rollout/success_rate", "rollout/spl")


def curve(run: Path) -> dict[str, np.ndarray]:
    files = sorted(run.glob("tb/*/events.out.tfevents.*"), key=lambda p: int(p.name.split(".")[3]))
    parts = []
    for f in files:
        ea = EventAccumulator(str(f), size_guidance={"scalars": 0})
        ea.Reload()
        if "rollout/frames" not in ea.Tags()["scalars"]:
            continue
        frames = {e.step: e.value for e in ea.Scalars("rollout/frames")}
        rows = {t: {e.step: e.value for e in ea.Scalars(t)} for t in TAGS}
        steps = sorted(s for s in frames if all(s in rows[t] for t in TAGS))
        parts.append(np.array([[frames[s], *(rows[t][s] for t in TAGS)] for s in steps]))
    kept = []
    for i, p in enumerate(parts):
        if i + 1 < len(parts) and len(parts[i + 1]):
            p = p[p[:, 0] < parts[i + 1][0, 0]]
        kept.append(p)
    data = np.concatenate(kept) if kept else np.zeros((0, 1 + len(TAGS)))
    return {"frames": data[:, 0], **{t: data[:, 1 + i] for i, t in enumerate(TAGS)}}


def running_mean(x: np.ndarray, n: int = 20) -> np.ndarray:
    c = np.cumsum(np.insert(x, 0, 0.0))
    return np.array([(c[i + 1] - c[max(0, i + 1 - n)]) / (i + 1 - max(0, i + 1 - n)) for i in range(len(x))])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--run", default="data/runs/semexp")
    ap.add_argument("--out", default="reports/figures/2026-12-18-semexp-curve.png")
    a = ap.parse_args()
    run = Path(a.run)
    c = curve(run)
    vals = [json.loads(line) for line in (run / "val.jsonl").read_text().splitlines()] if (run / "val.jsonl").is_file() else []
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    for ax, tag, name in zip(axes, TAGS, ("reward per episode", "success", "SPL"), strict=True):
        ax.plot(c["frames"] / 1e6, c[tag], color="0.8", lw=0.8, label="rollout")
        ax.plot(c["frames"] / 1e6, running_mean(c[tag]), color="C0", lw=1.6, label="running mean of 20")
        key = {"rollout/success_rate": "success", "rollout/spl": "spl"}.get(tag)
        if key and vals:
            ax.plot([v["frames"] / 1e6 for v in vals], [v[key] for v in vals], "o", color="C3", label="validation")
        ax.set_xlabel("frames (millions)")
        ax.set_title(name)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"SemExp PPO on mp3d train houses: {int(c['frames'][-1]) if len(c['frames']) else 0:,} frames")
    fig.tight_layout()
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.out, dpi=110)
    tail = slice(-40, None)
    print(json.dumps({"frames": int(c["frames"][-1]) if len(c["frames"]) else 0, "rollouts": len(c["frames"]),
                      "last_40_rollouts": {t: round(float(np.mean(c[t][tail])), 3) for t in TAGS},
                      "first_40_rollouts": {t: round(float(np.mean(c[t][:40])), 3) for t in TAGS}, "validations": vals}, indent=1))


if __name__ == "__main__":
    main()
