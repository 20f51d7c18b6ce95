#!/usr/bin/env python3
"""The model comparison of the gait benchmark (docs/VALIDATION.md, "Which model the calibration
data choose"): every variant is configs/gait_lowerlimb.toml with a few keys changed, calibrated
with `myodyn calibrate` and a 4-fold blocked cross-validation on the calibration trials (walk36
19-29 s, run81 0-20 s). The variants are ranked by the cross-validation's held-out moment term
(variants within 0.03 of the lowest are calibrated again with seeds 2 and 3 and ranked by the
mean over the three seeds; then AIC) -- numbers from the calibration trials only; the held-out trials' R2 is listed beside
them for information and chooses nothing.

Run from the repository root:  python3 scripts/gait_models.py [--quick] [--fresh]
(--quick leaves out the two elastic-tendon variants, ~11 of the ~19 minutes on 2 cores; a
variant whose configuration is unchanged since its last run is read back, --fresh redoes all).
Writes runs/gait_benchmark/models.md and models.json. Standard library only.
"""
import json
import pathlib
import re
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
BIN = ROOT / "target" / "release" / "myodyn"
OUT = ROOT / "runs" / "gait_benchmark" / "models"

SLACK_GLOBAL = re.compile(
    r'\[\[calibration\.parameter\]\]\nname = "tendon_slack_length_scale"\nbounds = \[0\.85, 1\.15\]\n'
)
SLACK_PER_MUSCLE = (
    '[[calibration.parameter]]\nname = "tendon_slack_length_scale"\nscope = "per_muscle"\n'
    "bounds = [0.9, 1.1]\n"
)
VMAX_FREE = '[[calibration.parameter]]\nname = "max_contraction_velocity"\nbounds = [5.0, 100.0]\n'
GROUPS = (
    '[[calibration.group]]\nname = "gastrocnemii"\nmuscles = ["med_gas_r", "lat_gas_r"]\n\n'
    '[[calibration.group]]\nname = "vasti"\nmuscles = ["vas_med_r", "vas_int_r", "vas_lat_r"]\n\n'
    '[[calibration.group]]\nname = "hamstrings"\nmuscles = ["bifemlh_r", "semimem_r"]\n'
)
TIED_GAINS = (
    GROUPS
    + '\n[[calibration.parameter]]\nname = "strength_gain"\nscope = "per_group"\nbounds = [0.2, 3.0]\n'
)


def without_comments(text):
    """The configuration's settings: its lines without comments and blank lines."""
    return [l for l in text.splitlines() if l.strip() and not l.lstrip().startswith("#")]


def shipped():
    return (ROOT / "configs" / "gait_lowerlimb.toml").read_text()


def with_parameters(text, block):
    """`block` added to the calibration parameters (before [cycles])."""
    marker = "\n[cycles]"
    assert marker in text
    i = text.index(marker)
    # Before the comment block that precedes [cycles].
    j = text.rfind("\n\n", 0, i)
    return text[: j + 1] + "\n" + block + text[j + 1 :]


def edit(text, old, new):
    assert old in text, old
    return text.replace(old, new, 1)


def base_without_choices(text):
    """The shipped configuration back at the benchmark's first model: one tendon-slack scale,
    gain bounds [0.5, 2.5], v_max fixed (so the variants below are each one step)."""
    text = re.sub(r"strength_gain_bounds = \[[^\]]*\]", "strength_gain_bounds = [0.5, 2.5]", text)
    for name in [
        "max_contraction_velocity",
        "activation_time_constant_s",
        "deactivation_time_constant_s",
    ]:
        text = re.sub(
            r'\[\[calibration\.parameter\]\]\nname = "' + name + r'"\nbounds = \[[^\]]*\]\n',
            "",
            text,
        )
    text = re.sub(
        r'\[\[calibration\.parameter\]\]\nname = "tendon_slack_length_scale"\nscope = "per_muscle"\nbounds = \[[^\]]*\]\n',
        '[[calibration.parameter]]\nname = "tendon_slack_length_scale"\nbounds = [0.85, 1.15]\n',
        text,
    )
    return text


def per_muscle_slack(text):
    return SLACK_GLOBAL.sub(SLACK_PER_MUSCLE, text)


def gains(low, high):
    return lambda t: re.sub(
        r"strength_gain_bounds = \[[^\]]*\]", f"strength_gain_bounds = [{low}, {high}]", t
    )


def tendon(kind):
    return lambda t: re.sub(r'^tendon = "[a-z_]+"', f'tendon = "{kind}"', t, count=1, flags=re.M)


def chain(*edits):
    def apply(text):
        for e in edits:
            text = e(text)
        return text

    return apply


def scope(name, value):
    return lambda t: edit(t, f'name = "{name}"\nbounds', f'name = "{name}"\nscope = "{value}"\nbounds')


VMAX = lambda t: with_parameters(t, VMAX_FREE)
def time_constants(activation_max, deactivation_min):
    """The first-order activation's two time constants free: activation in [0.005,
    activation_max] s, deactivation in [deactivation_min, 0.15] s."""
    return (
        f'[[calibration.parameter]]\nname = "activation_time_constant_s"\nbounds = [0.005, {activation_max}]\n\n'
        f'[[calibration.parameter]]\nname = "deactivation_time_constant_s"\nbounds = [{deactivation_min}, 0.15]\n'
    )


TIME_CONSTANTS = time_constants(0.05, 0.02)
# The activation time constant up to 0.2 s: in row 17 it ends on its 0.05 s bound. As an
# effective first-order filter it also stands for the envelopes' upstream low-pass; its lag,
# τ/(1 + (ωτ)²), is longer for slow signals than for fast ones, which is what walk36 and run81
# calibrated alone ask of a delay (0.14 s against 0.07 s).
SLOW_ACTIVATION = time_constants(0.2, 0.02)
# And the deactivation time constant down to 5 ms: in row 18 it ends on its 20 ms bound.
FAST_DEACTIVATION = time_constants(0.2, 0.005)
GASTROCNEMII_TIED = (
    '[[calibration.parameter]]\nname = "strength_gain"\nscope = "group"\n'
    'muscles = ["med_gas_r", "lat_gas_r"]\nbounds = [0.2, 3.0]\n'
)
TRICEPS_SURAE_AND_REST = (
    '[[calibration.group]]\nname = "triceps_surae"\nmuscles = ["soleus_r", "med_gas_r", "lat_gas_r"]\n\n'
    '[[calibration.group]]\nname = "other_muscles"\nmuscles = ["tib_ant_r", "rect_fem_r", "vas_med_r", '
    '"vas_int_r", "vas_lat_r", "bifemlh_r", "semimem_r", "bifemsh_r"]\n'
)
BEST = chain(per_muscle_slack, VMAX, gains(0.2, 3.0))
VARIANTS = [
    ("global slack scale, delay, shape, gains in [0.5, 2.5] (the previous model)", lambda t: t, False),
    ("per-muscle slack", per_muscle_slack, False),
    ("per-muscle slack, v_max free", chain(per_muscle_slack, VMAX), False),
    ("per-muscle slack, v_max free, gains in [0.2, 3]", BEST, False),
    ("4 with gains in [0.1, 5]", chain(per_muscle_slack, VMAX, gains(0.1, 5.0)), False),
    (
        "4 with gains tied: gastrocnemii, vasti, hamstrings",
        chain(BEST, lambda t: with_parameters(t, TIED_GAINS)),
        False,
    ),
    ("4 with a delay per muscle", chain(BEST, scope("delay_s", "per_muscle")), False),
    ("4 with a shape factor per muscle", chain(BEST, scope("shape_factor", "per_muscle")), False),
    (
        "dynamic elastic tendon, per-muscle slack, gains in [0.2, 3], v_max 10",
        chain(per_muscle_slack, gains(0.2, 3.0), tendon("elastic")),
        True,
    ),
    (
        "dynamic elastic tendon, per-muscle slack, gains in [0.2, 3], v_max free",
        chain(BEST, tendon("elastic")),
        True,
    ),
    (
        "4 with an optimal fibre length scale per muscle",
        chain(
            BEST,
            lambda t: with_parameters(
                t,
                '[[calibration.parameter]]\nname = "optimal_fiber_length_scale"\nscope = "per_muscle"\nbounds = [0.9, 1.1]\n',
            ),
        ),
        False,
    ),
    (
        "4 with the activation and deactivation time constants free",
        chain(
            BEST,
            lambda t: with_parameters(t, TIME_CONSTANTS),
        ),
        False,
    ),
    (
        "12 with the two gastrocnemii's gains tied",
        chain(
            BEST,
            lambda t: with_parameters(t, TIME_CONSTANTS),
            lambda t: with_parameters(t, GASTROCNEMII_TIED),
        ),
        False,
    ),
    (
        "12 with v_max per group: triceps surae, the other muscles",
        chain(
            BEST,
            lambda t: with_parameters(t, TIME_CONSTANTS),
            lambda t: with_parameters(t, TRICEPS_SURAE_AND_REST),
            scope("max_contraction_velocity", "per_group"),
        ),
        False,
    ),
    (
        "12 with a prior on the gains (prior_weight 0.01)",
        chain(
            BEST,
            lambda t: with_parameters(t, TIME_CONSTANTS),
            lambda t: edit(t, "generations = 3\n", "generations = 3\nprior_weight = 0.01\n"),
        ),
        False,
    ),
    (
        "12 with the time constants per group: triceps surae, the other muscles",
        chain(
            BEST,
            lambda t: with_parameters(t, TIME_CONSTANTS),
            lambda t: with_parameters(t, TRICEPS_SURAE_AND_REST),
            scope("activation_time_constant_s", "per_group"),
            scope("deactivation_time_constant_s", "per_group"),
        ),
        False,
    ),
    (
        "12 with gains in [0.1, 5]",
        chain(per_muscle_slack, VMAX, gains(0.1, 5.0), lambda t: with_parameters(t, TIME_CONSTANTS)),
        False,
    ),
    (
        "17 with the activation time constant up to 0.2 s",
        chain(per_muscle_slack, VMAX, gains(0.1, 5.0), lambda t: with_parameters(t, SLOW_ACTIVATION)),
        False,
    ),
    (
        "18 with the deactivation time constant down to 5 ms",
        chain(per_muscle_slack, VMAX, gains(0.1, 5.0), lambda t: with_parameters(t, FAST_DEACTIVATION)),
        False,
    ),
]


def r2(metrics, trial, dof):
    for t in metrics["trials"]:
        if t["trial"] == trial:
            for d in t["dofs"]:
                if d["dof"] == dof:
                    return d.get("without_flagged_cycles", d)["r_squared"]
    return float("nan")


def flagged(metrics, trial):
    for t in metrics["trials"]:
        if t["trial"] == trial:
            c = t.get("cycles") or {}
            return f'{c.get("flagged", 0)} of {c.get("count", 0)}'
    return ""


# Variants whose held-out term is within this of the best are calibrated again with the
# differential evolution's seeds 2 and 3, and the choice is the lowest mean over the three
# seeds: with the simplex polish alone the search's seed moved the held-out term by up to ~0.03,
# more than the closest variants differed; with the BFGS polish first (docs/calibration.md) it
# moves it by at most 0.006 (rows 14, 17, 18, 19), and the margin is kept.
SEED_MARGIN = 0.03
SEEDS = [2, 3]


def calibrate(name, text):
    """`myodyn calibrate` of the variant `text` into models/`name`, unless its configuration is
    unchanged since its last calibration (the elastic ones take minutes; --fresh, or deleting
    its folder, redoes it): (calibration.json, metrics.json, wall seconds)."""
    text = edit(text, 'dir = "../runs/gait_lowerlimb"', f'dir = "../runs/gait_benchmark/models/{name}"')
    config = ROOT / "configs" / f".models_{name}.toml"
    folder = OUT / name
    kept = OUT / f"{name}.toml"
    started = time.time()
    fresh = (
        "--fresh" not in sys.argv
        and kept.exists()
        and without_comments(kept.read_text()) == without_comments(text)
        and (folder / "calibration.json").exists()
    )
    if not fresh:
        config.write_text(text)
        try:
            done = subprocess.run(
                [str(BIN), "calibrate", str(config)], cwd=ROOT, capture_output=True, text=True
            )
        finally:
            config.unlink()
        if done.returncode != 0:
            sys.exit(f"{name}: myodyn calibrate failed:\n{done.stderr}")
        (OUT / f"{name}.txt").write_text(done.stdout)
        kept.write_text(text)
    cal = json.loads((folder / "calibration.json").read_text())
    met = json.loads((folder / "metrics.json").read_text())
    return cal, met, time.time() - started


def main():
    quick = "--quick" in sys.argv
    subprocess.run(["cargo", "build", "--release", "--quiet"], cwd=ROOT, check=True)
    OUT.mkdir(parents=True, exist_ok=True)
    base = base_without_choices(shipped())
    rows = []
    texts = {}
    for k, (label, make, elastic) in enumerate(VARIANTS, 1):
        if quick and elastic:
            continue
        name = f"variant_{k:02d}"
        text = make(base)
        text = re.sub(r"^cross_validation_folds = \d+\n", "", text, flags=re.M)
        text = edit(text, "generations = 3\n", "generations = 3\ncross_validation_folds = 4\n")
        texts[k] = text
        cal, met, wall = calibrate(name, text)
        cv = cal["cross_validation"]
        vmax = [p["calibrated"] for p in cal["parameters"] if p["parameter"].startswith("max_contraction_velocity")]
        row = {
            "number": k,
            "variant": label,
            "folder": str((OUT / name).relative_to(ROOT)),
            "parameters": len(cal["parameters"]),
            "moment_term": cal["moment_term"],
            "aic": cal["aic"],
            "cv_moment_term": cv["moment_term"],
            "cv_seeds": [cv["moment_term"]],
            "calibrate_s": cal["seconds"] - cv["seconds"],
            "cross_validation_s": cv["seconds"],
            "v_max": vmax[0] if vmax else None,
            "r2": {
                f"{t} {d}": r2(met, t, d)
                for t in ["walk36", "run81_first20", "walk45", "run81_rest"]
                for d in ["ankle_angle_r", "knee_angle_r"]
            },
            "flagged": {t: flagged(met, t) for t in ["walk36", "run81_first20", "walk45", "run81_rest"]},
            "wall_s": wall,
        }
        rows.append(row)
        print(f"{label}: CV {row['cv_moment_term']:.4f}, AIC {row['aic']:.1f}, {row['wall_s']:.0f} s", flush=True)
    lowest = min(r["cv_moment_term"] for r in rows)
    for row in rows:
        if row["cv_moment_term"] > lowest + SEED_MARGIN:
            continue
        for seed in SEEDS:
            text = edit(texts[row["number"]], "generations = 3\n", f"generations = 3\nseed = {seed}\n")
            cal, _, wall = calibrate(f"variant_{row['number']:02d}_seed{seed}", text)
            row["cv_seeds"].append(cal["cross_validation"]["moment_term"])
            print(f"{row['variant']}, seed {seed}: CV {row['cv_seeds'][-1]:.4f}, {wall:.0f} s", flush=True)
        row["cv_mean"] = sum(row["cv_seeds"]) / len(row["cv_seeds"])
    best = min(rows, key=lambda r: (r.get("cv_mean", float("inf")), r["cv_moment_term"], r["aic"]))
    lines = [
        "| # | variant | parameters | fit moment term | AIC | held-out moment term (4-fold CV) | the same, seeds 1, 2, 3 (mean) | calibrate (s) | v_max (l_opt/s) | walk36 ankle / knee R² | run81_first20 ankle / knee R² | **held out**: walk45 ankle / knee R² | **held out**: run81_rest ankle / knee R² |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        g = r["r2"]
        pair = lambda t: f'{g[t + " ankle_angle_r"]:.3f} / {g[t + " knee_angle_r"]:.3f}'
        mark = " **(chosen)**" if r is best else ""
        vmax = f'{r["v_max"]:.0f}' if r["v_max"] is not None else "10"
        seeds = (
            ", ".join(f"{v:.4f}" for v in r["cv_seeds"]) + f' (**{r["cv_mean"]:.4f}**)'
            if "cv_mean" in r
            else ""
        )
        lines.append(
            f'| {r["number"]} | {r["variant"]}{mark} | {r["parameters"]} | {r["moment_term"]:.4f} | {r["aic"]:.0f} | {r["cv_moment_term"]:.4f} | {seeds} | {r["calibrate_s"]:.1f} | {vmax} | {pair("walk36")} | {pair("run81_first20")} | {pair("walk45")} | {pair("run81_rest")} |'
        )
    f = rows[0]["flagged"]
    lines.append("")
    lines.append(
        "R² without flagged strides, from the seed-1 calibration. Strides flagged ([cycles]: distance rule and swing rule), the same in every row: "
        + ", ".join(f"{t} {v}" for t, v in f.items())
        + "."
    )
    (OUT.parent / "models.md").write_text("\n".join(lines) + "\n")
    (OUT.parent / "models.json").write_text(json.dumps(rows, indent=2) + "\n")
    print("\n".join(lines))
    print(f"\nchosen by the calibration trials' cross-validation: {best['variant']}")


if __name__ == "__main__":
    main()
