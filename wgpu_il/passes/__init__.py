"""One module per row of docs/PIPELINE.md's frame table. Each pass declares the textures it writes
(`outputs`), builds its pipeline once, and records itself into a command encoder."""
