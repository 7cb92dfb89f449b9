"""Stage 1: robot files (TOML, URDF) → the validated, frozen Robot."""
