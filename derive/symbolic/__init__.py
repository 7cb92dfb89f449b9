"""Stage 2: SymPy derivations over a Robot: kinematics, J̇, dynamics, their budget, DH extraction."""
