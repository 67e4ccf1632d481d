#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""Writes a trained model's card (README.md beside it) from what the tools measured: the model
file's configuration, train_act.py's train_log.json and viewpoint_sweep.py's JSON. No number in
the card is typed by hand.

  /usr/bin/python3 tools/train/model_card.py DIR [--sweep viewpoint.json] [--command "..."]
"""
import argparse
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from reference import st_io  # noqa: E402


def mib(path):
    return os.path.getsize(path) / 2**20


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--sweep")
    ap.add_argument("--command", default="")
    ap.add_argument("--demos-command", default="")
    ap.add_argument("--note", action="append", default=[], help="a paragraph to add after the summary")
    a = ap.parse_args(argv)
    model = os.path.join(a.dir, "model.safetensors")
    tensors, meta = st_io.load(model)
    cfg = json.loads(meta["adapt3r.config"])
    with open(os.path.join(a.dir, "train_log.json")) as f:
        log = json.load(f)
    args = log["args"]
    n_params = sum(int(v.size) for v in tensors.values())
    e, h, p = cfg["encoder"], cfg["head"], cfg["policy"]
    L = []
    w = L.append
    w("# lift_cube_act: a trained Adapt3R + ACT policy for the simulated task")
    w("")
    w("<!-- Written by tools/train/model_card.py from train_log.json, the model file and the sweep's JSON. -->")
    w("")
    w("What it does: lifts the red cube in `adapt3r-sim`'s scene (docs/sim.md) from two RGB-D cameras")
    w("(`agentview`, `robot0_eye_in_hand`) and the hand's proprioception, one 4-value action per 50 ms")
    w("step (delta hand position, gripper). Trained by behaviour cloning on scripted demonstrations,")
    w("evaluated closed loop in C++ (`adapt3r-sim eval`, `Policy::act`) on seeds it never saw.")
    w("")
    for note in a.note:
        w(note)
        w("")
    w("| | |")
    w("|---|---|")
    w(f"| file | `model.safetensors`, {mib(model):.1f} MiB, {n_params:,} values (float32) |")
    w(f"| encoder | Adapt3R: CLIP RN50 stem + layer1 + FPN (**random, frozen**), {e['hidden_dim']} channels, "
      f"{e['num_points']} points by feature-space FPS, hand-frame crop, NeRF positions, attention pooling "
      f"(width {e['extractor']['hidden_dim']}, {e['extractor']['num_heads']} heads) → {e['extractor']['out_channels']} |")
    execution = ("temporal aggregation on (the model is queried every step)" if p["temporal_agg"] else
                 f"temporal aggregation off, {p['action_horizon']} action(s) of each chunk per query")
    w(f"| head | ACT (DETR VAE), d_model {h['embed_dim']}, chunk {p['chunk_size']}, action dim {p['action_dim']} |")
    w(f"| execution | {execution} (`policy.temporal_agg`, `policy.action_horizon`: the authors' "
      f"inference keys; `adapt3r-sim eval --temporal-agg`, `--action-horizon` override them) |")
    w(f"| data | {log['demos']} successful scripted demonstrations (`{os.path.basename(args['demos'])}`), "
      f"{log['samples']} samples |")
    w(f"| training | {args['epochs']} epochs, {log['steps']} steps of batch {args['batch_size']}, AdamW lr "
      f"{args['lr']:g}, kl_weight {args['kl_weight']:g}, seed {args['seed']}; "
      f"{args['threads']} torch thread(s) |")
    clouds = f"point clouds {log['cache_seconds']:.0f} s"
    if args.get("cache") and log["cache_seconds"] < 60:
        clouds = "point clouds read from `--cache` (docs/training.md gives the time to compute them)"
    w(f"| time | {clouds}, training {log['train_seconds']:.0f} s, "
      f"all {log['total_seconds']:.0f} s ({log['total_seconds'] / 60:.1f} min) on this 2-core VM |")
    w(f"| final loss | {log['epochs'][-1]['loss']:.4f} (L1 {log['epochs'][-1]['l1']:.4f}, normalised actions) |")
    w("")
    if a.demos_command or a.command:
        w("Reproduce:")
        w("")
        w("```sh")
        if a.demos_command:
            w(a.demos_command)
        if a.command:
            w(a.command)
        w("```")
        w("")
    w("![training loss](loss.png)")
    w("")
    if a.sweep:
        with open(a.sweep) as f:
            sw = json.load(f)
        w(f"## Evaluation: success over {sw['episodes']} episodes per viewpoint (seeds {sw['seed']}–"
          f"{sw['seed'] + sw['episodes'] - 1})")
        w("")
        agg = sw.get("conditions_temporal_agg")
        w("| agentview azimuth shift | height change | successes | rate | unstable | act p50 / p99 (1 thread) |"
          + (" with temporal aggregation |" if agg else ""))
        w("|---:|---:|---:|---:|---:|---|" + ("---:|" if agg else ""))
        for k, r in enumerate(sw["conditions"]):
            w(f"| {r['camera_shift_deg']:+.0f}° | {100 * r['camera_height_m']:+.0f} cm | "
              f"{r['successes']}/{r['episodes']} | {100.0 * r['successes'] / r['episodes']:.0f} % | {r['unstable']} | "
              f"{r['latency_ms_p50']:.1f} / {r['latency_ms_p99']:.1f} ms |"
              + (f" {agg[k]['successes']}/{agg[k]['episodes']} |" if agg else ""))
        w("")
        if agg:
            w("The last column is the same weights executed as the authors' default does (`--temporal-agg on`:")
            w("each step averages the predictions of the last chunk-size queries for it); docs/training.md")
            w("says why it loses.")
            w("")
        w(f"Measured by `tools/train/viewpoint_sweep.py` in {sw['wall_seconds']:.0f} s. "
          "![viewpoint robustness](../../../docs/images/viewpoint.png)")
        w("")
    w("Parity: `parity_observation.safetensors` and `parity_expected.safetensors` hold an observation")
    w("and the chunk the training code's own torch modules computed on it; `test_policy` checks the C++")
    w("policy against it (1e-5 relative, FPS indices identical, 1 and 2 threads bitwise equal).")
    with open(os.path.join(a.dir, "README.md"), "w") as f:
        f.write("\n".join(L) + "\n")
    print(f"wrote {os.path.join(a.dir, 'README.md')}")


if __name__ == "__main__":
    main()
