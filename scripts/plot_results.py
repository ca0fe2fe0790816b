#!/usr/bin/env python3
"""Plots of the paper's experiments from the CSV files of bench_reproduce_paper (docs/RESULTS.md).

    bench_reproduce_paper --out OUT            # writes OUT/*.csv (and OUT/square_fold*_h4.pcd)
    python3 scripts/plot_results.py OUT docs/img [--markdown]

Needs matplotlib (Debian 12: `apt-get install python3-matplotlib`; it installs into the system
Python, /usr/bin/python3). Writes, for each CSV present in OUT:
    fig3_cylinder.png     Fig. 3: L f for f = v^2 on the cylinder, four operators, vs point index
    fig5_histograms.png   Fig. 5: histograms of |L Y_1^0 + 2 Y_1^0| per point, PB-MHB vs Belkin
    fig13_square.png      Fig. 13: L f for f = v on the flat / folded square vs point index
    convergence.png       relative eigenvalue error of bands 1-5 vs number of points (log-log)
    fig12_square_h4.png   Fig. 12: the four H^4 renders OUT/fig12_fold*.png side by side, if present
With --markdown, also prints Tables 1 and 2 as Markdown (for docs/RESULTS.md).
Only the standard library and matplotlib: no numpy-specific code paths are needed.
"""
import csv
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt  # noqa: E402


def read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def fnum(text):
    try:
        return float(text)
    except ValueError:
        return float("nan")


def save(fig, out_dir, name):
    path = os.path.join(out_dir, name)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print("wrote", path)


def plot_fig3(rows, out_dir):
    delta = fnum(rows[0]["delta"])
    index = [int(r["index"]) for r in rows]
    v = [fnum(r["v"]) for r in rows]
    panels = [("pbmhb", "(a) PB-MHB $\\hat L_P^t f$"), ("belkin", "(b) Belkin $L_P^t f$"),
              ("graph", "(c) graph Laplacian $L_G f$"), ("belkin_sym", "(d) $(L_P^t + (L_P^t)^T)/2\\, f$")]
    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    n = len(rows)
    for ax, (key, title) in zip(axes.flat, panels):
        y = [fnum(r[key]) for r in rows]
        ax.plot(index, y, ",", color="tab:blue", rasterized=True)
        ax.axhline(2.0, color="k", lw=0.8, ls="--", label="$\\Delta f = 2$")
        # the rims: kernel cut by the open ends (not read in the paper either)
        rim = [i for i, vi in zip(index, v) if vi < delta or vi > 4.0 - delta]
        if rim:
            lo = max(i for i in rim if v[i] < 2.0) if any(v[i] < 2.0 for i in rim) else 0
            hi = min(i for i in rim if v[i] > 2.0) if any(v[i] > 2.0 for i in rim) else n
            ax.axvspan(0, lo, color="0.9")
            ax.axvspan(hi, n, color="0.9")
        inner = [yi for yi, vi in zip(y, v) if delta <= vi <= 4.0 - delta and math.isfinite(yi)]
        if inner:
            lo_y, hi_y = min(inner + [2.0]), max(inner + [2.0])
            pad = max(0.05, 0.1 * (hi_y - lo_y))
            ax.set_ylim(lo_y - pad, hi_y + pad)
        ax.set_title(title)
        ax.set_xlabel("point index (ordered by v)")
        ax.set_ylabel("L f")
        ax.legend(loc="best", fontsize=8)
    fig.suptitle("Fig. 3: cylinder r = 1, height 4, %d points, f = v$^2$ (grey: within $\\delta$ of a rim, "
                 "y axis fitted to the interior)" % n, fontsize=10)
    fig.tight_layout()
    save(fig, out_dir, "fig3_cylinder.png")


def plot_fig5(rows, out_dir):
    clouds = []
    for r in rows:
        if r["cloud"] not in clouds:
            clouds.append(r["cloud"])
    fig, axes = plt.subplots(1, len(clouds), figsize=(4.2 * len(clouds), 3.6))
    if len(clouds) == 1:
        axes = [axes]
    for ax, cloud in zip(axes, clouds):
        data = {}
        for op in ("Belkin", "PB-MHB"):
            data[op] = [max(fnum(r["error"]), 1e-12) for r in rows if r["cloud"] == cloud and r["operator"] == op]
        lo = math.floor(math.log10(min(min(d) for d in data.values() if d)))
        hi = math.ceil(math.log10(max(max(d) for d in data.values() if d)))
        lo = max(lo, hi - 7)
        bins = [10 ** (lo + k * (hi - lo) / 60.0) for k in range(61)]
        for op, color in (("Belkin", "tab:red"), ("PB-MHB", "tab:blue")):
            d = data[op]
            mean = sum(d) / len(d)
            ax.hist(d, bins=bins, alpha=0.6, color=color, label="%s (mean %.2g)" % (op, mean))
        ax.set_xscale("log")
        ax.set_title(cloud)
        ax.set_xlabel("|L Y$_1^0$ + 2 Y$_1^0$| per point")
        ax.set_ylabel("points")
        ax.legend(fontsize=8)
    fig.suptitle("Fig. 5: error of L Y$_1^0$ on the unit sphere (log-scale bins)", fontsize=10)
    fig.tight_layout()
    save(fig, out_dir, "fig5_histograms.png")


def plot_fig13(rows, out_dir):
    index = [int(r["index"]) for r in rows]
    folds = [("fold0", "(a) flat"), ("fold30", "(b) folded 30$^\\circ$"), ("fold70", "(c) folded 70$^\\circ$"),
             ("fold120", "(d) folded 120$^\\circ$")]
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharey=True)
    for ax, (key, title) in zip(axes.flat, folds):
        y = [fnum(r[key]) for r in rows]
        ax.plot(index, y, ".", ms=1.5, color="tab:blue", rasterized=True)
        ax.set_yscale("symlog", linthresh=1e-3)
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_title(title)
        ax.set_xlabel("point index (= 101 v-row + u-column)")
        ax.set_ylabel("L f")
    fig.suptitle("Fig. 13: L f for f = v on the 101 x 101 unit square ($\\Delta f = 0$); symlog y "
                 "(linear below 1e-3)", fontsize=10)
    fig.tight_layout()
    save(fig, out_dir, "fig13_square.png")


def plot_convergence(rows, out_dir):
    bands = sorted({int(r["band"]) for r in rows})
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    styles = [("raw", "-", "o"), ("corrected", ":", "s"), ("extrapolated", "--", "^")]
    fig, ax = plt.subplots(figsize=(8, 5.5))
    for b, band in enumerate(bands):
        sub = sorted((r for r in rows if int(r["band"]) == band), key=lambda r: int(r["n"]))
        n = [int(r["n"]) for r in sub]
        for name, ls, marker in styles:
            y = [fnum(r[name]) for r in sub]
            ax.loglog(n, y, ls=ls, marker=marker, ms=4, color=colors[b % len(colors)],
                      label="l = %d (%d)  %s" % (band, band * (band + 1), name))
    n_all = sorted({int(r["n"]) for r in rows})
    first = [r for r in rows if int(r["band"]) == bands[-1] and int(r["n"]) == n_all[0]]
    if first:  # reference slope, parallel to (half of) the raw error of the highest band
        ref = 0.5 * fnum(first[0]["raw"])
        ax.loglog(n_all, [ref * n_all[0] / x for x in n_all], color="0.5", lw=0.8,
                  label="slope $n^{-1}$ = O(h$^2$)")
    ax.set_xlabel("number of points (Fibonacci unit sphere)")
    ax.set_ylabel("mean |$\\lambda_i$ - l(l+1)| / l(l+1) over band l")
    ax.set_title("Eigenvalue convergence, bands 1-5: raw (solid), corrected (dotted), extrapolated (dashed)",
                 fontsize=10)
    ax.legend(fontsize=6.5, ncol=3)
    ax.grid(True, which="both", lw=0.3)
    fig.tight_layout()
    save(fig, out_dir, "convergence.png")


def combine_fig12(in_dir, out_dir):
    import matplotlib.image as mpimg
    paths = [os.path.join(in_dir, "fig12_fold%d.png" % f) for f in (0, 30, 70, 120)]
    if not all(os.path.exists(p) for p in paths):
        return
    titles = ["(a) flat", "(b) 30$^\\circ$", "(c) 70$^\\circ$", "(d) 120$^\\circ$"]
    fig, axes = plt.subplots(1, 4, figsize=(16, 4.4))
    for ax, p, t in zip(axes, paths, titles):
        ax.imshow(mpimg.imread(p))
        ax.set_title(t)
        ax.axis("off")
    fig.suptitle("Fig. 12: H$^4$ of the 101 x 101 square, flat and folded along v = 0.5", fontsize=10)
    fig.tight_layout()
    save(fig, out_dir, "fig12_square_h4.png")


def markdown_tables(in_dir):
    t1 = os.path.join(in_dir, "table1.csv")
    if os.path.exists(t1):
        print("\n| Model | our cloud | #points | t_op (s) | [CPU s] | t_eigen, 100 bases (s) | [CPU s] | "
              "solver only (s) | nnz(S) | paper #points | paper t_LBO | paper t_eigen |")
        print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
        paper_points = {"Sphere": "4,002", "Eight": "7,678", "Cylinder": "90,300", "Rabbit": "248,304",
                        "Chinese Lion": "611,222"}
        for r in read(t1):
            print("| %s | %s | %s | %.2f | %.2f | %.2f | %.2f | %.2f | %s | %s | %s | %s |" % (
                r["model"], r["ours"], "{:,}".format(int(r["points"])), fnum(r["t_operator"]),
                fnum(r["cpu_operator"]), fnum(r["t_eigen"]), fnum(r["cpu_eigen"]), fnum(r["t_solver"]),
                "{:,}".format(int(r["nonzeros"])), paper_points.get(r["model"], "?"), r["paper_t_lbo"],
                r["paper_t_eigen"]))
    t2 = os.path.join(in_dir, "table2.csv")
    if os.path.exists(t2):
        rows = read(t2)
        clouds = []
        for r in rows:
            if r["cloud"] not in clouds:
                clouds.append(r["cloud"])

        def row(cloud, op, h):
            return next(x for x in rows if x["cloud"] == cloud and x["operator"] == op and x["H"] == h)

        print("\n| #Points | H | range | E_inf | paper E_inf | λ reported (raw) | paper λ |")
        print("|---|---|---|---:|---:|---:|---:|")
        for cloud in clouds:
            for h in ("H1", "H2", "H3"):
                r = row(cloud, "PB-MHB", h)
                print("| %s | H^%s | [%.3f, %.3f] | %.5f | %s | %.5f (%.5f) | %s |" % (
                    cloud if h == "H1" else "", h[1], fnum(r["min"]), fnum(r["max"]), fnum(r["einf"]),
                    r["paper_einf"], fnum(r["lambda"]), fnum(r["lambda_raw"]), r["paper_lambda"]))
        print("\n| #Points | H | GL range | E_inf | paper E_inf | λ | paper λ | KL range | E_inf | paper E_inf | λ | "
              "paper λ |")
        print("|---|---|---|---:|---:|---:|---:|---|---:|---:|---:|---:|")
        for cloud in clouds:
            for h in ("H1", "H2", "H3"):
                cells = [cloud if h == "H1" else "", "H^%s" % h[1]]
                for op in ("GL", "KL"):
                    r = row(cloud, op, h)
                    cells += ["[%.3f, %.3f]" % (fnum(r["min"]), fnum(r["max"])), "%.5f" % fnum(r["einf"]),
                              r["paper_einf"], "%.4g" % fnum(r["lambda"]), r["paper_lambda"]]
                print("| " + " | ".join(cells) + " |")


def main(argv):
    args = [a for a in argv[1:] if not a.startswith("--")]
    if len(args) != 2 or any(a in ("-h", "--help") for a in argv[1:]):
        print(__doc__)
        return 0 if any(a in ("-h", "--help") for a in argv[1:]) else 2
    in_dir, out_dir = args
    os.makedirs(out_dir, exist_ok=True)
    jobs = [("fig3_cylinder.csv", plot_fig3), ("fig5_sphere_errors.csv", plot_fig5),
            ("fig13_square.csv", plot_fig13), ("convergence.csv", plot_convergence)]
    done = 0
    for name, job in jobs:
        path = os.path.join(in_dir, name)
        if os.path.exists(path):
            job(read(path), out_dir)
            done += 1
    combine_fig12(in_dir, out_dir)
    if "--markdown" in argv:
        markdown_tables(in_dir)
    if done == 0:
        print("Error: no CSV file of bench_reproduce_paper in %s" % in_dir, file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
