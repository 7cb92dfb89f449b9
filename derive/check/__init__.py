"""Checks against independent tools: derive verify, the oracles, URDF export."""
