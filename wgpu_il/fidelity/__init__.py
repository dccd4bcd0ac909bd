"""Fidelity against ground truth: path-traced references of a scene's direct light and of its
exact one-bounce diffuse indirect light (Mitsuba 3, an optional dependency), and the measures
that compare the renderer with them (docs/FIDELITY.md).

- `mitsuba_scene`: a `Scene` as a Mitsuba scene with every convention of ours (glTF spot
  falloff as a Python emitter plugin, candela/lux, diffuse albedo and base-colour textures,
  the pinhole camera shading pixel centres, double-sided materials);
- `reference`: renders, saves and loads references (`.npz` + `.json` of the settings); the
  built-in scenes' references ship in `references/` and need no Mitsuba to read;
- `compare`: relative RMSE of the direct and indirect light and the indirect energy share per
  image region, against a reference, edge pixels masked.
"""
