"""Stage 4: the generated tree: in-memory rendering, manifest, atomic swap, --check."""
