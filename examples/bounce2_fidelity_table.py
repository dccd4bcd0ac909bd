"""The two-bounce table of docs/FIDELITY.md ("Two bounces"): bounces=1 and bounces=2 of the
built-in scenes at 256² against the committed one- and two-bounce path-traced references.

    python examples/bounce2_fidelity_table.py [--grid 16,32,64] [--json OUT.json]

Rows: each scene at bounces=1, and at bounces=2 for every --grid G (default settings
otherwise: hybrid gather, indirect shadows auto). Columns: the indirect light (first + second
bounce) against reference one-bounce + two-bounce, the whole image against direct + both, and
the second bounce alone (ours: bounces=2 minus bounces=1) against the two-bounce reference;
each as rel. RMSE and energy share of the image's thirds (wgpu_il/fidelity/bounce2.py).
"""

from __future__ import annotations

import json

from wgpu_il.cli.script import comma_list, run_script, script_parser, whole


def main(argv=None):
    p = script_parser()
    p.add_argument("--grid", default="32", type=comma_list(whole(1, 64)))  # bounce2_grid's range
    p.add_argument("--scenes", default="cornell,occluder")
    p.add_argument("--json")
    args = p.parse_args(argv)

    from wgpu_il import Renderer
    from wgpu_il.fidelity.bounce2 import load_two_bounce, measure_two_bounce
    from wgpu_il.scenes.builtins import builtin_scene

    renderer = Renderer(256, 256)
    rows = []
    for name in args.scenes.split(","):
        scene = builtin_scene(name)
        two = load_two_bounce(name, scene)
        configs = [{"bounces": 1}] + [{"bounces": 2, "bounce2_grid": g} for g in args.grid]
        for settings in configs:
            m = measure_two_bounce(scene, name, renderer, two, **settings)
            rows.append({"scene": name, "settings": settings, **m})
    head = ("| scene | bounces | G | indirect rel. RMSE | indirect: whole / top / middle / bottom "
            "| image rel. RMSE | image: whole / top / middle / bottom | 2nd bounce rel. RMSE | "
            "2nd bounce: whole / top / middle / bottom |")
    print(head)
    print("|" + "---|" * 10)

    def shares(f):
        return " / ".join(f"{100 * f['share'][k]:.0f} %" for k in ("whole", "top", "middle",
                                                                    "bottom"))

    for r in rows:
        b2 = r.get("bounce2")
        s = r["settings"]
        print(f"| {r['scene']} | {s['bounces']} | {s.get('bounce2_grid', '–')} | "
              f"{r['indirect']['rel_rmse']:.3f} | {shares(r['indirect'])} | "
              f"{r['image']['rel_rmse']:.3f} | {shares(r['image'])} | "
              + (f"{b2['rel_rmse']:.3f} | {shares(b2)} |" if b2 else "– | – |"))
    for r in rows[:1] + [r for r in rows if r["scene"] != rows[0]["scene"]][:1]:
        print(f"\n{r['scene']}: the second bounce is {100 * r['reference_bounce2_fraction']:.1f} % "
              f"of the reference's indirect light; reference noise {r['reference_noise']}")
    if args.json:
        from pathlib import Path

        from wgpu_il.output.files import atomic_path

        # whole or not at all, as every writer of the package: a failure keeps the last table
        with atomic_path(Path(args.json)) as tmp:
            tmp.write_text(json.dumps(rows, indent=1) + "\n")
    return rows


if __name__ == "__main__":
    run_script(main)  # bad input: one line, exit status 1
