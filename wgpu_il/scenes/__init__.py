"""Scene sources: glTF and OBJ files, the built-in scenes, glTF animation and glTF export."""
