"""Built-in scenes: TOML files and their meshes."""
