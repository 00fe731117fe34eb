"""Test helpers: where the shipped ``pretrained:acrobot-hardware`` passes the position limit under ``hardware_2025``
(docs/hardware_stage.md, "The late limit and half-width plants in one command"): its only forced reset on the
held-out seeds 10-19, none on 0-9. Re-shipping the file changes these facts here, once."""

from __future__ import annotations

SEED = 11
SCHEDULED_BEFORE = 2  # scheduled resets before it (5.06-6.06 s and 10.23-11.23 s)
FORCED_AT = 12.266  # s: the next swing-up winds a joint past 3.5π
DURATION = 13.0  # s: a trial that ends after the forced reset and before the next scheduled one
