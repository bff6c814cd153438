"""Smoke detection: crisp rules (57)–(59), the fuzzy likelihood system (60)–(66) and its EKF
tuning (67)–(71) — spec §7, thesis Chapter 5. Submodules are imported on use (this package is
imported by :mod:`firesight.config` for :class:`~firesight.config.smoke.SmokeConfig`)."""
