"""One module per row of docs/PIPELINE.md's frame table (the shadow structures of row 5 in
`structures/`). Each pass declares the textures it writes (`outputs`) and its bindings by name
(`bindings`), builds its pipelines once per `key(settings)`, and records itself with
`record(encoder, ctx)` from the frame's FrameContext (base.py; docs/ARCHITECTURE.md)."""
