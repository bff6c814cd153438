"""Optical flows (spec §3): Horn–Schunck (5)–(7), Lucas–Kanade (8)–(9), optimal mass transport
(13)–(17) and its features (20)–(23). Import from the submodules."""
