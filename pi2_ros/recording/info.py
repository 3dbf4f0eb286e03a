"""``pi2 bag info PATH``: what a recorded run is -- topics, counts, duration, configuration, final cost."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("path", help="bag folder (or the .mcap file in it)")
    parser.add_argument("--json", action="store_true", help="print a JSON object instead of text")
    parser.add_argument("--no-config", action="store_true", help="leave out the run's configuration")


def summarize(path: str) -> dict[str, Any]:
    """The facts `pi2 bag info` prints, as a dict (raises BagError)."""
    from pi2_ros.recording.run import load_run

    run = load_run(path, topics=("/pi2/policy_updates", "/pi2/rollout_results"))
    info = run.run_info
    first = run.updates[0] if run.updates else None
    accepted = {(m.update, m.rollout) for m in run.results if m.run_id == info.run_id and m.status == 0}
    return {
        "path": str(run.path),
        "duration_s": run.duration_s,
        "topics": {t.name: {"type": t.msgtype, "count": t.count} for t in run.topics.values()},
        "message_count": sum(t.count for t in run.topics.values()),
        "run_id": info.run_id,
        "task": info.task,
        "algorithm": info.algorithm,
        "seed": int(info.seed),
        "contract_version": int(info.contract_version),
        "updates": len(run.updates),
        "rollouts": len(accepted),
        "first_update_cost": float(first.noiseless_cost) if first is not None else None,
        "final_cost": run.final_cost if run.updates else None,
        "recording_seconds": float(run.custom_data["pi2.recording_seconds"])
        if "pi2.recording_seconds" in run.custom_data else None,
        "custom_data": run.custom_data,
        "config": run.config.to_dict(),
        "versions": run.versions,
    }


def format_text(s: dict[str, Any], config: bool = True) -> str:
    import yaml

    lines = [
        f"bag:        {s['path']}",
        f"run:        {s['run_id']} (task {s['task']}, {s['algorithm']}, seed {s['seed']}, "
        f"contract v{s['contract_version']})",
        f"duration:   {s['duration_s']:.3f} s",
        f"messages:   {s['message_count']}",
    ]
    width = max(len(t) for t in s["topics"])
    for name, t in s["topics"].items():
        lines.append(f"  {name:<{width}}  {t['count']:>7}  {t['type']}")
    cost = "n/a" if s["final_cost"] is None else f"{s['final_cost']:.6g}"
    first = "n/a" if s["first_update_cost"] is None else f"{s['first_update_cost']:.6g}"
    lines.append(f"updates:    {s['updates']} ({s['rollouts']} roll-outs accepted)")
    lines.append(f"final cost: {cost} (noiseless, after the last update; after the first: {first})")
    if s["recording_seconds"] is not None:
        lines.append(f"recording:  {s['recording_seconds']:.3f} s spent in the recorder")
    extra = {k: v for k, v in s["custom_data"].items() if k != "pi2.recording_seconds"}
    for k, v in extra.items():
        lines.append(f"{k}: {v}")
    if config:
        lines.append("config:")
        lines += ["  " + x for x in yaml.safe_dump(s["config"], sort_keys=False).rstrip().splitlines()]
        lines.append("versions:")
        lines += ["  " + x for x in yaml.safe_dump(s["versions"], sort_keys=True).rstrip().splitlines()]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from pi2_ros.recording.reader import BagError

    try:
        s = summarize(args.path)
    except BagError as exc:
        print(f"pi2 bag info: {exc}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(s, indent=2, default=str))
    else:
        print(format_text(s, config=not args.no_config))
    return 0
