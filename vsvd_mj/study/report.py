"""`study.md`: the paper's claims checked point by point, written from the study's rows.

Every sentence with a number is generated from the rows; nothing here is typed in from a run.
The claims (Xu & Ahmadian 2013):

- Fig. 18 / conclusion (1): on/off control keeps the inside rear tire more loaded (about +1200 N).
- Fig. 14: the DYC keeps the yaw-rate error small (within ±0.015 rad/s); the DYC lowers it.
- Conclusion (3): DYC together with on/off gives better lateral control than DYC alone in severe
  turning, because the inside rear tire keeps the load its brake needs.
- Fig. 13: the speed falls from 80 km/h to about 72-77 km/h in 6 s.
And the goal of the coordinated controller (this testbed's): RMS error against the desired
vehicle no larger than the better of dyc and dyc_onoff, inside-rear minimum F_z no lower than
dyc's, at the near-limit points (`NEAR_LIMIT`).
"""

from __future__ import annotations

import math

from .grid import NO_INTEGRAL, PAPER_POINT, ROW_VARIANTS, TRADEOFF, StudyGrid, default_front_share
from .grid import family as grid_family

NEAR_LIMIT = (0.75, 0.96)
"""Near-limit points: the uncontrolled car's inside rear tire uses this fraction of its peak lateral
force at its load (`rl_friction_use_max`): from three quarters of it up to the limit criterion of
`limit` (0.95, with the search's margin); beyond, the use saturates near 0.97 and the car slides."""
PAPER_GAIN = 1200.0
"""N: the paper's Fig. 18 gain of on/off at the inside rear."""
PAPER_SPEED = (72.0, 77.0)
"""km/h: the paper's Fig. 13 speeds at 6 s."""
PAPER_ERROR = 0.015
"""rad/s: the paper's Fig. 14 band."""


def _idx(rows):
    return {(r["strut_model"], r["speed_kph"], r["brake_max"], r["amplitude"], r["variant"]): r for r in rows}


def _amps(values) -> str:
    values = sorted(values)
    return ", ".join(f"{a:g}" for a in values) if values else "none"


def _median(values) -> float:
    v = sorted(values)
    if not v:
        return math.nan
    k = len(v) // 2
    return v[k] if len(v) % 2 else 0.5 * (v[k - 1] + v[k])


def _n(k: int, noun: str) -> str:
    return f"{k} {noun}" + ("" if k == 1 else "s")


def _f(x, fmt="{:.3f}"):
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else fmt.format(x)


def study_md(rows: list[dict], *, grid: StudyGrid, limit_amplitude: float | None, seconds: float,
             workers: int) -> str:
    ix = _idx(rows)
    models = list(dict.fromkeys(r["strut_model"] for r in rows))
    speeds = sorted({r["speed_kph"] for r in rows})
    brakes = sorted({r["brake_max"] for r in rows})
    amps = sorted({r["amplitude"] for r in rows})
    v0 = PAPER_POINT[1] if PAPER_POINT[1] in speeds else speeds[0]
    b0 = brakes[0]
    L = ["# The paper's claims across the handling range", "",
         f"Grid: amplitudes {_amps(amps)} rad; speeds {', '.join(f'{v:g}' for v in speeds)} km/h; strut models "
         f"{', '.join(models)}; DYC brake limits {', '.join(f'{b:g}' for b in brakes)} N per tire. "
         f"{len(rows)} rows, {grid.n_points} points × {len(ROW_VARIANTS)} variants, in {seconds:.0f} s on "
         f"{workers} worker(s).",
         "Yaw-rate errors are RMS over 1–6 s against the desired (2-DOF) vehicle at the scenario's speed; "
         "the inside rear tire is rl (left turn). Paper values: Xu & Ahmadian 2013, Figs. 13, 14, 18 and "
         "conclusions (1) and (3).", ""]
    if limit_amplitude is not None:
        L += [f"The paper's-regime scenario (`scenarios/paper_step_steer_limit.toml`) steps {limit_amplitude:.3g} rad: "
              "the smallest amplitude at which the uncontrolled car's inside rear tire reaches 95 % of its peak "
              "lateral force at its load (80 km/h, `chain`).", ""]
    # --- the short table ---
    L += [f"## At {v0:g} km/h, brake limit {b0:g} N", "",
          "| strut model | δ (rad) | uncontrolled peak a_y (m/s²) | speed at 6 s (km/h) | rl friction use | "
          "on/off gain F_z rl (N) | RMS error uncontrolled / onoff / dyc / dyc_onoff / coordinated (rad/s) |",
          "|---|---|---|---|---|---|---|"]
    for m in models:
        for a in amps:
            u = ix.get((m, v0, b0, a, "uncontrolled"))
            if u is None:
                continue
            errs = " / ".join(_f(ix[(m, v0, b0, a, n)]["rms_yaw_error_desired"])
                              for n in ("uncontrolled", "onoff", "dyc", "dyc_onoff", "coordinated"))
            L.append(f"| {m} | {a:g} | {u['peak_ay']:.2f} | {u['final_speed_kph']:.1f} | "
                     f"{_f(u['rl_friction_use_max'], '{:.2f}')} | "
                     f"{ix[(m, v0, b0, a, 'onoff')]['fz_rl_gain_mean']:+.0f} | "
                     f"{errs} |")
    L.append("")
    # --- the claims, per strut model ---
    for m in models:
        L += [f"## Strut model `{m}`", ""]
        for v in speeds:
            g = {a: ix[(m, v, b0, a, "onoff")]["fz_rl_gain_mean"] for a in amps if (m, v, b0, a, "onoff") in ix}
            pos = [a for a, x in g.items() if x > 0]
            big = [a for a, x in g.items() if x >= 0.75 * PAPER_GAIN]
            amax = max(g, key=g.get)
            L.append(f"- **On/off raises the inside-rear load (Fig. 18, conclusion 1)** at {v:g} km/h: the gain is "
                     f"positive at δ = {_amps(pos)} rad and at least 75 % of the paper's +{PAPER_GAIN:.0f} N at "
                     f"δ = {_amps(big)} rad; largest {g[amax]:+.0f} N at {amax:g} rad"
                     + (f"; at the paper's point {g[PAPER_POINT[0]]:+.0f} N" if v == PAPER_POINT[1]
                        and PAPER_POINT[0] in g else "") + ".")
        for b in brakes:
            better, worse = [], []
            for a in amps:
                d, do = ix.get((m, v0, b, a, "dyc")), ix.get((m, v0, b, a, "dyc_onoff"))
                if d is None:
                    continue
                (better if do["rms_yaw_error_desired"] < d["rms_yaw_error_desired"] else worse).append(a)
            L.append(f"- **DYC + on/off tracks better than DYC alone (conclusion 3)**, {v0:g} km/h, {b:g} N: holds at "
                     f"δ = {_amps(better)} rad; fails at δ = {_amps(worse)} rad.")
        helps = [a for a in amps if ix[(m, v0, b0, a, "dyc")]["rms_yaw_error_desired"]
                 < ix[(m, v0, b0, a, "uncontrolled")]["rms_yaw_error_desired"]]
        band = [a for a in amps if ix[(m, v0, b0, a, "dyc")]["rms_yaw_error_ref"] <= PAPER_ERROR]
        L.append(f"- **DYC lowers the yaw-rate error (Fig. 14)**, {v0:g} km/h, {b0:g} N: at δ = {_amps(helps)} rad; "
                 f"its error against its own reference is within ±{PAPER_ERROR} rad/s (RMS) at δ = {_amps(band)} rad.")
        still = [a for a in amps if (m, v0, brakes[-1], a, "dyc") in ix
                 and ix[(m, v0, brakes[-1], a, "dyc_onoff")]["rms_yaw_error_desired"]
                 >= ix[(m, v0, brakes[-1], a, "dyc")]["rms_yaw_error_desired"]]
        onoff_worse = [a for a in amps if ix[(m, v0, b0, a, "onoff")]["rms_yaw_error_desired"]
                       > ix[(m, v0, b0, a, "uncontrolled")]["rms_yaw_error_desired"]]
        ratios = [ix[(m, v0, b0, a, "onoff")]["rms_yaw_error_desired"]
                  / ix[(m, v0, b0, a, "uncontrolled")]["rms_yaw_error_desired"] for a in amps]
        L.append(f"- *Why conclusion 3 fails where it does:* on/off alone raises the yaw-rate error over the "
                 f"uncontrolled car's at δ = {_amps(onoff_worse)} rad (by {min(ratios):.2f}× to {max(ratios):.2f}×): "
                 "stiffening the front moves lateral load transfer to the front axle (Eq. 11–14), whose lateral "
                 "capacity falls with it (load sensitivity), and understeer is that axle's limit. The extra "
                 "inside-rear load does not buy it back through the DYC's brake"
                 + (f": with the brake limit raised to {brakes[-1]:g} N, DYC + on/off still tracks worse than DYC "
                    f"alone at δ = {_amps(still)} rad." if len(brakes) > 1 else "."))
        sp = [a for a in amps if PAPER_SPEED[0] <= ix[(m, v0, b0, a, "uncontrolled")]["final_speed_kph"]
              <= PAPER_SPEED[1]]
        pp = ix.get((m, v0, b0, PAPER_POINT[0], "uncontrolled"))
        L.append(f"- **Speed at 6 s of 72–77 km/h (Fig. 13)**, uncontrolled, {v0:g} km/h: at δ = {_amps(sp)} rad"
                 + (f"; at the paper's point {pp['final_speed_kph']:.0f} km/h" if pp else "") + ".")
        L.append("")
    # --- the coordinated controller's goal ---
    L += ["## The coordinated controller's goal", "",
          f"Near-limit points: the uncontrolled car's inside-rear friction use between {NEAR_LIMIT[0]:g} and "
          f"{NEAR_LIMIT[1]:g}. Goal: RMS error (desired) ≤ min(dyc, dyc_onoff) and min F_z rl ≥ dyc's, both at "
          "the same DYC brake limit.", "",
          "| strut model | km/h | brake N | δ rad | RMS coordinated / best of dyc, dyc_onoff "
          "| min F_z rl coordinated / dyc | peak a_y coordinated / dyc | goal |", "|---|---|---|---|---|---|---|---|"]
    near = [(m, v, b, a) for m in models for v in speeds for b in brakes for a in amps
            if (m, v, b, a, "uncontrolled") in ix
            and NEAR_LIMIT[0] <= ix[(m, v, b, a, "uncontrolled")]["uncontrolled_rl_friction_use"] <= NEAR_LIMIT[1]]

    def verdict(p, name):
        c, d, do = (ix[(*p, n)] for n in (name, "dyc", "dyc_onoff"))
        best = min(d["rms_yaw_error_desired"], do["rms_yaw_error_desired"])
        return c["rms_yaw_error_desired"] - best, c["fz_rl_min"] - d["fz_rl_min"]

    def met(p, name):
        de, df = verdict(p, name)
        return de <= 0.0 and df >= 0.0

    for p in near:
        c, d = ix[(*p, "coordinated")], ix[(*p, "dyc")]
        de, df = verdict(p, "coordinated")
        why = "met" if de <= 0.0 and df >= 0.0 else ", ".join(
            [*([] if de <= 0.0 else ["error"]), *([] if df >= 0.0 else ["min F_z"])]) + " not met"
        L.append(f"| {p[0]} | {p[1]:g} | {p[2]:g} | {p[3]:g} | {c['rms_yaw_error_desired']:.4f} / "
                 f"{c['rms_yaw_error_desired'] - de:.4f} | {c['fz_rl_min']:.0f} / {d['fz_rl_min']:.0f} | "
                 f"{c['peak_ay']:.2f} / {d['peak_ay']:.2f} | {why} |")
    n_met = sum(met(p, "coordinated") for p in near)
    by_brake = {b: [p for p in near if p[2] == b] for b in brakes}
    L += ["", f"Met at {n_met} of {len(near)} near-limit points ("
          + ", ".join(f"{sum(met(p, 'coordinated') for p in ps)} of {len(ps)} at {b:g} N" for b, ps in by_brake.items())
          + ")."]
    # --- the trade-off along the family ---
    family = [n for n in grid_family() if near and (*near[0], n) in ix]
    if near and len(family) > 1:
        share = {"coordinated": f"{default_front_share():g} (default)",
                 **{n: (f"{x:g}" if x > 0 else "off") for n, x in TRADEOFF.items()}}
        L += ["", "## The goal's two halves along the coordinated family", "",
              "The same controller with other base shares χ_b of the lateral load transfer for the front (the "
              "target adds the share the integral moment's lateral acceleration brings; off: the front is never "
              "stiffened in understeer). A higher χ_b moves load transfer to the front axle, which loads the "
              "inside rear tire and costs the front axle lateral capacity (load sensitivity), i.e. yaw tracking.",
              "", "| χ_b | goal met at (of " + str(len(near)) + ") | "
              + " | ".join(f"at {b:g} N" for b in brakes) + " | median Δ RMS error vs best (rad/s) "
              "| median Δ min F_z rl vs dyc (N) |", "|---|---|" + "---|" * len(brakes) + "---|---|"]
        for n in family:
            d = [verdict(p, n) for p in near]
            L.append(f"| {share[n]} | {sum(met(p, n) for p in near)} | "
                     + " | ".join(str(sum(met(p, n) for p in ps)) for ps in by_brake.values())
                     + f" | {_median([x[0] for x in d]):+.4f} | {_median([x[1] for x in d]):+.0f} |")
        any_met = [p for p in near if any(met(p, n) for n in family)]
        none = [p for p in near if p not in any_met]
        L += ["", f"Some member meets the goal at {len(any_met)} of {len(near)} points; none does at {len(none)}."]
        lo, hi = family[0], family[-1]
        for m in models:
            ps = [p for p in near if p[0] == m]
            slopes = []
            for p in ps:
                e0, e1 = ix[(*p, lo)]["rms_yaw_error_desired"], ix[(*p, hi)]["rms_yaw_error_desired"]
                f0, f1 = ix[(*p, lo)]["fz_rl_min"], ix[(*p, hi)]["fz_rl_min"]
                if f1 - f0 > 1.0:
                    slopes.append((e1 - e0) / (f1 - f0))
            if slopes:
                L.append(f"- `{m}`: from χ_b {share[lo]} to {share[hi]} the inside rear's minimum rises by "
                         f"{_median([ix[(*p, hi)]['fz_rl_min'] - ix[(*p, lo)]['fz_rl_min'] for p in ps]):+.0f} N "
                         f"(median) at a price of {_median(slopes) * 1e5:+.1f}e-5 rad/s of RMS error per newton "
                         "(median; negative: both improve).")
        if none:
            L += ["", "Where no member meets it (the member closest to the goal, its shortfalls):", ""]
            for p in none:
                best = min(family, key=lambda n: max(verdict(p, n)[0] / 1e-3, -verdict(p, n)[1] / 10.0))
                de, df = verdict(p, best)
                d3 = ix[(*p, "dyc")]
                L.append(f"- {p[0]}, {p[1]:g} km/h, {p[2]:g} N, δ = {p[3]:g} rad: χ_b {share[best]}: RMS error "
                         f"{de:+.4f} rad/s against the best of dyc/dyc_onoff, min F_z rl {df:+.0f} N against dyc's "
                         f"({d3['fz_rl_min']:.0f} N).")
        won = [verdict(p, n) for p in near for n in family if met(p, n)]
        if won:
            L += ["", f"Where a member meets the goal it is by a median of {-_median([w[0] for w in won]):.4f} rad/s "
                  f"of RMS error and {_median([w[1] for w in won]):.0f} N of inside-rear load."]
    # --- the default's misses, by the half that fails ---
    if near:
        miss = [p for p in near if not met(p, "coordinated")]
        load_only = [p for p in miss if verdict(p, "coordinated")[0] <= 0.0]
        error_only = [p for p in miss if verdict(p, "coordinated")[1] >= 0.0]
        top = {(m, v): max(r["peak_ay"] for r in rows if r["strut_model"] == m and r["speed_kph"] == v
                            and r["variant"] == "uncontrolled") for m in models for v in speeds}

        def by_model(ps):
            return ", ".join(f"{sum(p[0] == m for p in ps)} on `{m}`" for m in models if any(p[0] == m for p in ps))

        def at_limit(p):  # the uncontrolled car's peak a_y within 5 % of the grid's highest at its speed and strut
            return ix[(*p, "uncontrolled")]["peak_ay"] >= 0.95 * top[(p[0], p[1])]

        limit_words = ("at the friction limit (the uncontrolled car's peak a_y within 5 % of the highest at its "
                       "speed and strut model in the grid)")

        def _at_limit(ps):
            n = sum(at_limit(p) for p in ps)
            return f" {n} of them {'is' if n == 1 else 'are'} {limit_words}." if n else ""

        L += ["", "## Why the default misses where it does", ""]
        if load_only:
            de = -_median([verdict(p, "coordinated")[0] for p in load_only])
            dfz = -_median([verdict(p, "coordinated")[1] for p in load_only])
            day = _median([ix[(*p, "coordinated")]["peak_ay"] - ix[(*p, "dyc")]["peak_ay"] for p in load_only])
            at_low = sum(p[2] == brakes[0] for p in load_only)
            L.append(f"- **Load short, tracking to spare** at {_n(len(load_only), 'point')} ({by_model(load_only)}; "
                     f"{at_low} at {brakes[0]:g} N): the coordinated car tracks better by a median of {de:.4f} rad/s "
                     f"{'and turns harder' if day > 0 else 'without turning harder'} (peak a_y {day:+.2f} m/s² against "
                     "dyc's, median), and the inside rear misses "
                     f"dyc's minimum by a median of {dfz:.0f} N. The front is asked to take the share of the transfer "
                     "that extra lateral acceleration brings"
                     + (", and a strut that lets a moved share creep back (the viscous `chain`, τ = c/k2) holds "
                        "it only while its damper is stiff" if any(p[0] == "chain" for p in load_only) else "")
                     + ("; at the lower brake limit dyc's gain (brake_max·track/2) is the lowest, so it turns "
                        "gentlest and keeps the most inside-rear load" if at_low else "")
                     + "." + _at_limit(load_only))
        if error_only:
            near_sat = [p for p in error_only if at_limit(p)]
            de = _median([verdict(p, "coordinated")[0] for p in error_only])
            dfz = _median([verdict(p, "coordinated")[1] for p in error_only])
            L.append(f"- **Error over, load to spare** at {_n(len(error_only), 'point')} "
                     f"({by_model(error_only)}): by a median of {de:.4f} rad/s, with {dfz:.0f} N of inside-rear "
                     "load to spare. Where the strut holds a moved share at once, the share taken for the "
                     "integral's lateral acceleration over-pays the load half, and what it costs the front axle "
                     "(load sensitivity; the price per newton is in the family above) shows in tracking."
                     + (f" {len(near_sat)} of them {'is' if len(near_sat) == 1 else 'are'} {limit_words}: "
                        "there a yaw moment hardly "
                        "raises the lateral acceleration, the integral moment's braking costs speed, and the error "
                        "against the desired vehicle, which keeps the scenario's speed, is mostly speed."
                        if near_sat else ""))
        both = [p for p in miss if p not in load_only and p not in error_only]
        if both:
            L.append(f"- **Both halves missed** at {_n(len(both), 'point')} ({by_model(both)}).")
    # --- what the integral moment buys ---
    if near and (*near[0], NO_INTEGRAL) in ix:
        def summary(n):
            d = [verdict(p, n) for p in near]
            ref = _median([ix[(*p, n)]["rms_yaw_error_ref"] for p in near])
            return (sum(met(p, n) for p in near), _median([x[0] for x in d]), _median([x[1] for x in d]), ref)

        w, wo = summary("coordinated"), summary(NO_INTEGRAL)
        L += ["", "## What the integral moment buys", "",
              "The default against the same controller without its integral moment (`coordinated_no_integral`: the "
              "fuzzy surface alone, and no share added for it), at the near-limit points:", "",
              "| | goal met at (of " + str(len(near)) + ") | median Δ RMS error vs best (rad/s) "
              "| median Δ min F_z rl vs dyc (N) | median RMS error vs its own reference (rad/s) |",
              "|---|---|---|---|---|",
              f"| with the integral (default) | {w[0]} | {w[1]:+.4f} | {w[2]:+.0f} | {w[3]:.4f} |",
              f"| without | {wo[0]} | {wo[1]:+.4f} | {wo[2]:+.0f} | {wo[3]:.4f} |"]
    # --- regime ---
    L += ["", "## Which regime the paper's figures resemble", ""]
    for m in models:
        match = [a for a in amps if PAPER_SPEED[0] - 2 <= ix[(m, v0, b0, a, "uncontrolled")]["final_speed_kph"]
                 <= PAPER_SPEED[1] + 2 and ix[(m, v0, b0, a, "onoff")]["fz_rl_gain_mean"] >= 0.75 * PAPER_GAIN]
        L.append(f"- `{m}`: speed at 6 s within 2 km/h of 72–77 km/h *and* an on/off gain ≥ 75 % of +1200 N at "
                 f"{v0:g} km/h: δ = {_amps(match)} rad.")
    return "\n".join(L) + "\n"
