"""The robot: its pinocchio model (:mod:`.robot`), the MuJoCo <-> pinocchio state
conversion (:mod:`.conventions`), shared kinematic formulas (:mod:`.kinematics`) and
initial postures (:mod:`.posture`)."""
