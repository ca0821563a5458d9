"""Figures of the study, drawn from its rows (PNG, written atomically).

(a) `fig_a_inside_rear_gain.png`: the on/off controller's inside-rear normal-force gain (mean
    1-6 s, the paper's Fig. 18 quantity) against the uncontrolled car's peak |a_y|, one line per
    strut model (solid 80 km/h; dashed 60, dotted 100 km/h).
(b) `fig_b_yaw_error.png`: RMS yaw-rate error against the desired vehicle, per variant, against
    the uncontrolled car's peak |a_y|; one panel per strut model (80 km/h, the first brake limit).
(c) `fig_c_final_speed.png`: speed at 6 s, the same layout, with the paper's Fig. 13 band.
(d) `fig_d_tradeoff.png`: the coordinated controller's family (`grid.TRADEOFF`, front_share from off
    to 0.52) at every near-limit point: its inside-rear minimum minus dyc's against its RMS error
    minus the better of dyc and dyc_onoff's, one line per point through the family in χ_b order;
    the goal is the lower right quadrant.
The paper's point (0.1 rad, 80 km/h) is marked with a star, the paper's-regime scenario
(`scenarios/paper_step_steer_limit.toml`) with a diamond.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..output import atomic_path
from .grid import PAPER_POINT, VARIANTS, default_front_share, family

STRUT_COLORS = {"chain": "tab:blue", "chain-yield": "tab:orange", "equivalent": "tab:green"}
SPEED_STYLES = {60.0: "--", 80.0: "-", 100.0: ":"}
VARIANT_STYLE = {"desired": ("k", "--"), "uncontrolled": ("tab:gray", "-"), "onoff": ("tab:red", "-"),
                 "dyc": ("tab:blue", "-"), "dyc_onoff": ("tab:purple", "-"), "coordinated": ("tab:green", "-")}


def _series(rows, x_key, y_key, **where):
    sel = [r for r in rows if all(r[k] == v for k, v in where.items())]
    sel.sort(key=lambda r: r["amplitude"])
    return (np.array([r[x_key] for r in sel], float), np.array([r[y_key] for r in sel], float),
            np.array([r["amplitude"] for r in sel], float))


def _mark(ax, x, y, amp, target, marker, label):
    if target is None:
        return
    i = np.flatnonzero(np.isclose(amp, target, atol=1e-9))
    if i.size:
        ax.plot(x[i], y[i], marker=marker, ms=11, mfc="none", mec="k", ls="none", label=label)
    elif amp.size > 1 and amp.min() < target < amp.max():
        ax.plot(np.interp(target, amp, x), np.interp(target, amp, y), marker=marker, ms=11, mfc="none", mec="k",
                ls="none", label=label)


def _save(fig, path: Path):
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)


def draw_all(rows: list[dict], out: Path, *, limit_amplitude: float | None) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    models = list(dict.fromkeys(r["strut_model"] for r in rows))
    speeds = sorted({r["speed_kph"] for r in rows})
    brakes = sorted({r["brake_max"] for r in rows})
    main_speed = PAPER_POINT[1] if PAPER_POINT[1] in speeds else speeds[0]
    b0 = brakes[0]
    written = []
    marks = [(PAPER_POINT[0], "*", "paper's point (0.1 rad, 80 km/h)"),
             (limit_amplitude, "D", f"paper's regime scenario ({limit_amplitude:.3g} rad)" if limit_amplitude else "")]

    fig, ax = plt.subplots(figsize=(8, 5))
    for m in models:
        for v in speeds:
            x, y, amp = _series(rows, "uncontrolled_peak_ay", "fz_rl_gain_mean", strut_model=m, speed_kph=v,
                                brake_max=b0, variant="onoff")
            ax.plot(x, y, color=STRUT_COLORS.get(m), ls=SPEED_STYLES.get(v, "-"), marker=".",
                    label=f"{m}, {v:g} km/h")
            if v == main_speed:
                for target, marker, label in marks:
                    _mark(ax, x, y, amp, target, marker, label if m == models[0] else None)
    ax.axhline(1200.0, color="k", lw=0.8, ls="-.", label="paper Fig. 18: about +1200 N")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("uncontrolled car's peak |a_y| (m/s²)")
    ax.set_ylabel("on/off − uncontrolled, inside rear F_z, mean 1–6 s (N)")
    ax.set_title("(a) Inside-rear normal-force gain of on/off control across the handling range")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    _save(fig, out / "fig_a_inside_rear_gain.png")
    plt.close(fig)
    written.append(out / "fig_a_inside_rear_gain.png")

    for name, key, ylabel, title, band in (
            ("fig_b_yaw_error.png", "rms_yaw_error_desired", "RMS ω_r − ω_rd (desired vehicle), 1–6 s (rad/s)",
             "(b) Yaw-rate error against the desired vehicle", (0.0, 0.015, "paper Fig. 14: within ±0.015 rad/s")),
            ("fig_c_final_speed.png", "final_speed_kph", "speed at 6 s (km/h)", "(c) Final speed",
             (72.0, 77.0, "paper Fig. 13: 72–77 km/h"))):
        fig, axes = plt.subplots(1, len(models), figsize=(5 * len(models), 4.4), sharey=True, squeeze=False)
        for ax, m in zip(axes[0], models, strict=True):
            for var in VARIANTS:
                if var == "desired" and key == "rms_yaw_error_desired":
                    continue
                x, y, amp = _series(rows, "uncontrolled_peak_ay", key, strut_model=m, speed_kph=main_speed,
                                    brake_max=b0, variant=var)
                color, ls = VARIANT_STYLE.get(var, (None, "-"))
                ax.plot(x, y, color=color, ls=ls, marker=".", label=var)
                if var == "uncontrolled":
                    for target, marker, label in marks:
                        _mark(ax, x, y, amp, target, marker, label)
            ax.axhspan(band[0], band[1], color="g", alpha=0.12, label=band[2])
            ax.set_title(f"{m}, {main_speed:g} km/h, brake limit {b0:g} N", fontsize=9)
            ax.set_xlabel("uncontrolled car's peak |a_y| (m/s²)")
            ax.grid(True, alpha=0.3)
            if key == "rms_yaw_error_desired":
                ax.set_yscale("log")
        axes[0][0].set_ylabel(ylabel)
        axes[0][0].legend(fontsize=7)
        fig.suptitle(title)
        fig.tight_layout()
        _save(fig, out / name)
        plt.close(fig)
        written.append(out / name)
    written.append(_draw_tradeoff(plt, rows, out))
    return written


def _draw_tradeoff(plt, rows, out: Path) -> Path:
    from .report import NEAR_LIMIT

    ix = {(r["strut_model"], r["speed_kph"], r["brake_max"], r["amplitude"], r["variant"]): r for r in rows}
    order = family()
    fig, ax = plt.subplots(figsize=(8, 5.5))
    seen = set()
    for (m, v, b, a, name), u in ix.items():
        if name != "uncontrolled" or not NEAR_LIMIT[0] <= u["uncontrolled_rl_friction_use"] <= NEAR_LIMIT[1]:
            continue
        if any((m, v, b, a, n) not in ix for n in (*order, "dyc", "dyc_onoff")):
            continue
        d, do = ix[(m, v, b, a, "dyc")], ix[(m, v, b, a, "dyc_onoff")]
        best = min(d["rms_yaw_error_desired"], do["rms_yaw_error_desired"])
        x = [ix[(m, v, b, a, n)]["fz_rl_min"] - d["fz_rl_min"] for n in order]
        y = [1e3 * (ix[(m, v, b, a, n)]["rms_yaw_error_desired"] - best) for n in order]
        label = f"{m}, {b:g} N" if (m, b) not in seen else None
        seen.add((m, b))
        ax.plot(x, y, color=STRUT_COLORS.get(m), ls="-" if b == min(r["brake_max"] for r in rows) else "--",
                lw=0.8, alpha=0.8, label=label)
        ax.plot(x[order.index("coordinated")], y[order.index("coordinated")], "o", color=STRUT_COLORS.get(m), ms=3)
    ax.axhline(0.0, color="k", lw=0.6)
    ax.axvline(0.0, color="k", lw=0.6)
    xl, yl = ax.get_xlim(), ax.get_ylim()
    ax.fill_between([0.0, xl[1]], yl[0], 0.0, color="g", alpha=0.12, label="goal met (both halves)")
    ax.set_xlim(xl)
    ax.set_ylim(yl)
    ax.set_xlabel("min F_z rl − dyc's (N)")
    ax.set_ylabel("RMS error − best of dyc, dyc_onoff (10⁻³ rad/s)")
    ax.set_title("(d) The coordinated family at the near-limit points: front_share off → 0.52 "
                 f"(dot: the default {default_front_share():g})", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    path = out / "fig_d_tradeoff.png"
    _save(fig, path)
    plt.close(fig)
    return path
