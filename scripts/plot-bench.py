#!/usr/bin/python3
"""Plots the committed benchmark results (bench-results/*.json and *.jsonl) as PNGs.

Usage: scripts/plot-bench.py [--results DIR] [--out DIR]   (defaults: bench-results, docs/plots)

Writes, from whatever results are there (a plot whose inputs are missing is skipped, with a line
saying so):
  checks-throughput.png   ESDF vs occupancy (FCL on an OctoMap) state checks per second, per robot
  esdf-error.png          the ESDF's signed distance error against ground truth (map - truth),
                          default map vs the plain field, per dataset and voxel size
  plan-families.png       planning success and median time per MotionBenchMaker family, ESDF vs
                          occupancy on the same perceived maps
  frame-time.png          TSDF integration and ESDF update time per frame vs voxel size
Needs Debian's python3-matplotlib (scripts/install-deps.sh installs it).
"""

import argparse
import glob
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)


def load(results_dir):
    """Every JSON object in results_dir's *.json (one object or a list) and *.jsonl (one per line)."""
    objects = []
    for path in sorted(glob.glob(os.path.join(results_dir, "*.json"))):
        with open(path) as f:
            data = json.load(f)
        for o in data if isinstance(data, list) else [data]:
            o["_file"] = os.path.basename(path)
            objects.append(o)
    for path in sorted(glob.glob(os.path.join(results_dir, "*.jsonl"))):
        with open(path) as f:
            for line in f:
                if line.strip():
                    o = json.loads(line)
                    o["_file"] = os.path.basename(path)
                    objects.append(o)
    return objects


def of(objects, benchmark):
    return [o for o in objects if o.get("benchmark") == benchmark]


def dataset_name(o):
    d = o.get("dataset", "?")
    if d.startswith("replica:"):
        return "Replica office0"
    if d.startswith("replica-render:"):
        return "Replica (rendered trajectory)"
    return d


def save(fig, out_dir, name):
    path = os.path.join(out_dir, name)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print("plot-bench: wrote", path)


def plot_checks(objects, out_dir):
    runs = [o for o in of(objects, "checks") if "esdf_state_checks_per_s" in o]
    if not runs:
        return print("plot-bench: no checks results: checks-throughput.png skipped")
    runs.sort(key=lambda o: o.get("robot", ""))
    labels = [f"{os.path.basename(o['robot']).split('.')[0]}\n{o['spheres']} spheres" for o in runs]
    series = [("ESDF, report", "esdf_state_checks_per_s", "#1f77b4"),
              ("occupancy, report", "occupancy_state_checks_per_s", "#ff7f0e"),
              ("ESDF, valid?", "esdf_validity_checks_per_s", "#aec7e8"),
              ("occupancy, valid?", "occupancy_validity_checks_per_s", "#ffbb78")]
    fig, ax = plt.subplots(figsize=(8, 4.5))
    width = 0.2
    for k, (name, key, colour) in enumerate(series):
        xs = [i + (k - 1.5) * width for i in range(len(runs))]
        ax.bar(xs, [o.get(key, 0) for o in runs], width, label=name, color=colour)
    for i, o in enumerate(runs):
        if o.get("esdf_over_occupancy"):
            ax.text(i - 1.5 * width, o["esdf_state_checks_per_s"] * 1.2, f"{o['esdf_over_occupancy']:.0f}x",
                    ha="center", fontsize=9)
    ax.set_yscale("log")
    ax.set_ylim(top=8 * max(o["esdf_state_checks_per_s"] for o in runs))
    ax.set_xticks(range(len(runs)))
    ax.set_xticklabels(labels)
    ax.set_ylabel("robot states checked per second (one core)")
    ax.set_title("State checks: ESDF vs occupancy (FCL on OctoMap), same scans")
    ax.legend(fontsize=8, ncol=2, loc="upper right")
    ax.grid(axis="y", which="both", alpha=0.3)
    save(fig, out_dir, "checks-throughput.png")


def plot_esdf_error(objects, out_dir):
    runs = [o for o in of(objects, "esdf") if "sdf_signed_error_hist_counts" in o]
    if not runs:
        return print("plot-bench: no esdf results with error histograms: esdf-error.png skipped")
    groups = {}
    for o in runs:
        groups.setdefault((dataset_name(o), o["voxel_size_m"]), []).append(o)
    keys = sorted(groups, key=lambda k: (k[0], -k[1]))
    fig, axes = plt.subplots(len(keys), 1, figsize=(8, 2.6 * len(keys)), squeeze=False)
    for ax, key in zip(axes[:, 0], keys):
        for o in groups[key]:
            plain = not (o.get("edge_sites") or o.get("frontier_sites") or o.get("return_sites"))
            counts = o["sdf_signed_error_hist_counts"]
            lo = o["sdf_signed_error_hist_lo_cm"]
            xs = [lo + i for i in range(len(counts))]
            label = ("plain field (TSDF crossings only)" if plain else "default map (edge, frontier, return sites)")
            label += f": p99.9 overstatement {o['sdf_overstatement_p999_cm']:.1f} cm"
            ax.step(xs, counts, where="post", label=label, color="#d62728" if plain else "#1f77b4")
        voxel_cm = 100 * key[1]
        ax.axvspan(0, voxel_cm, color="#ffcc80", alpha=0.35, label=f"overstating by up to one voxel ({voxel_cm:.0f} cm)")
        ax.axvspan(voxel_cm, max(voxel_cm * 8, 40), color="#ef9a9a", alpha=0.35, label="overstating by more")
        ax.axvline(0, color="black", lw=0.8)
        ax.set_yscale("log")
        ax.set_xlim(min(o["sdf_signed_error_hist_lo_cm"] for o in groups[key]), max(voxel_cm * 8, 40))
        ax.set_title(f"{key[0]}, {voxel_cm:.0f} cm voxels: ESDF minus true distance at observed free points")
        ax.set_xlabel("map - truth (cm); > 0: the map claims more clearance than there is")
        ax.set_ylabel("points")
        ax.legend(fontsize=7, loc="upper left")
    save(fig, out_dir, "esdf-error.png")


def family_stats(o):
    """{family: (success_rate, plan_ms_median)} from a plan result's per-family keys."""
    out = {}
    for k, v in o.items():
        if k.endswith("_success_rate") and not k.startswith(("success", "solved")):
            family = k[: -len("_success_rate")]
            if family + "_problems" in o:
                out[family] = (v, o.get(family + "_plan_ms_median"))
    return out


def plot_plan_families(objects, out_dir):
    runs = [o for o in of(objects, "plan") if o.get("map") == "perceived"]
    by_checker = {}
    for o in runs:
        by_checker.setdefault(o.get("checker"), []).append(o)
    # The newest run that has both checkers on the same problems and planner.
    pairs = [(e, c) for e in by_checker.get("esdf", []) for c in by_checker.get("occupancy", [])
             if e["_file"] == c["_file"] and e.get("planner") == c.get("planner")]
    if not pairs:
        return print("plot-bench: no plan results with both checkers in one file: plan-families.png skipped")
    esdf, occ = pairs[-1]
    fe, fo = family_stats(esdf), family_stats(occ)
    families = sorted(set(fe) & set(fo))
    short = [f.replace("_panda", "").replace("_", " ") for f in families]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    width = 0.38
    xs = range(len(families))
    a1.bar([x - width / 2 for x in xs], [fe[f][0] for f in families], width, label="ESDF", color="#1f77b4")
    a1.bar([x + width / 2 for x in xs], [fo[f][0] for f in families], width, label="occupancy", color="#ff7f0e")
    a1.set_ylim(0, 1.05)
    a1.set_ylabel("success rate")
    a2.bar([x - width / 2 for x in xs], [fe[f][1] for f in families], width, label="ESDF", color="#1f77b4")
    a2.bar([x + width / 2 for x in xs], [fo[f][1] for f in families], width, label="occupancy", color="#ff7f0e")
    a2.set_yscale("log")
    a2.set_ylabel("plan time, median (ms; failures count)")
    for a in (a1, a2):
        a.set_xticks(list(xs))
        a.set_xticklabels(short, rotation=30, ha="right", fontsize=8)
        a.legend(fontsize=8)
        a.grid(axis="y", alpha=0.3)
    n = esdf.get("problems")
    fig.suptitle(f"MotionBenchMaker Panda, perceived maps, {esdf.get('planner')} {esdf.get('time_limit_s')} s, "
                 f"{n} problems ({esdf['_file']})", fontsize=10)
    save(fig, out_dir, "plan-families.png")


def plot_frame_time(objects, out_dir):
    runs = [o for o in of(objects, "esdf") if "integrate_ms_p50" in o and "esdf_ms_per_update" in o
            and o.get("esdf") == "incremental" and (o.get("edge_sites") or o.get("frontier_sites"))]
    if not runs:
        return print("plot-bench: no esdf results of the default map: frame-time.png skipped")
    groups = {}
    for o in runs:
        # The default's threads where a run with --threads 1 is committed beside it.
        by_voxel = groups.setdefault(dataset_name(o), {})
        seen = by_voxel.get(o["voxel_size_m"])
        if seen is None or o.get("threads", 1) > seen.get("threads", 1):
            by_voxel[o["voxel_size_m"]] = o
    fig, ax = plt.subplots(figsize=(8, 4.5))
    styles = iter([("o", "#1f77b4"), ("s", "#2ca02c"), ("d", "#9467bd"), ("^", "#8c564b")])
    for name, by_voxel in sorted(groups.items()):
        voxels = sorted(by_voxel)
        m, colour = next(styles, ("o", "black"))
        cm = [100 * v for v in voxels]
        ax.plot(cm, [by_voxel[v]["integrate_ms_p50"] for v in voxels], "--" + m, color=colour,
                label=f"{name}: TSDF integration")
        ax.plot(cm, [by_voxel[v]["esdf_ms_per_update"] for v in voxels], "-" + m, color=colour, mfc="white",
                label=f"{name}: ESDF update")
    ax.axhline(33.3, color="grey", lw=0.8, ls=":")
    ax.text(ax.get_xlim()[0], 36, "33 ms (a 30 Hz camera)", fontsize=8, color="grey")
    ax.set_yscale("log")
    ax.set_xlabel("voxel size (cm)")
    ax.set_ylabel("ms per frame, median (one thread)")
    ax.set_title("TSDF and ESDF time per frame, default map")
    ax.legend(fontsize=8)
    ax.grid(which="both", alpha=0.3)
    save(fig, out_dir, "frame-time.png")


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--results", default=os.path.join(here, "..", "bench-results"))
    parser.add_argument("--out", default=os.path.join(here, "..", "docs", "plots"))
    args = parser.parse_args()
    objects = load(args.results)
    if not objects:
        sys.exit(f"plot-bench: no results in {args.results}")
    os.makedirs(args.out, exist_ok=True)
    plot_checks(objects, args.out)
    plot_esdf_error(objects, args.out)
    plot_plan_families(objects, args.out)
    plot_frame_time(objects, args.out)


if __name__ == "__main__":
    main()
