"""Visible ↔ infrared registration (spec §6, eqs. (55)–(56)).

``s·q_IR = H·q_vis``: :mod:`.homography` fits H from intrinsics + rotation, from ≥ 4 point
correspondences (normalised DLT, RANSAC) or from a calibration pattern seen by both cameras
(:mod:`.lattice`: the board from the lattice of one square colour, for heated boards);
:mod:`.calibration` saves and loads H with both image sizes in a TOML calibration file.
"""
