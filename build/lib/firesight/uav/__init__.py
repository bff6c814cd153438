"""The UAV (spec §8–§9, thesis §3.2–3.3): quadrotor model and controller, camera and synthetic
scene, the search–confirm–observe mission with the detector in the loop, and geolocation.

Modules: :mod:`.params` (vehicle/controller/camera numbers with sources), :mod:`.dynamics`
((26)–(28), RK4), :mod:`.control` (LQR + sliding mode), :mod:`.planner` (lawnmower),
:mod:`.mission` (state machine), :mod:`.camera` (pinhole, homography rendering), :mod:`.scene`
(forest/lab, fire, smoke, IR), :mod:`.geo` (pixel → ground), :mod:`.scenario` (TOML),
:mod:`.sim` (the loop), :mod:`.outputs` (files and plots).
"""
