"""The robot: its pinocchio model (:mod:`.robot`), the MuJoCo <-> pinocchio state
conversion (:mod:`.conventions`), shared kinematic formulas (:mod:`.kinematics`), initial
postures (:mod:`.posture`), and the scene builder that turns a URDF or any MJCF into the
MuJoCo scene viip simulates (:mod:`.scene`, with :mod:`.source`, :mod:`.frames`,
:mod:`.feet`, :mod:`.inertia`, :mod:`.joints`, :mod:`.world`)."""
