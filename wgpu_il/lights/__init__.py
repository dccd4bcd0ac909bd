"""Lights: one typed struct per light kind, lights written as text, emissive meshes, the
light and trace budgets, and the frame of several light views."""
