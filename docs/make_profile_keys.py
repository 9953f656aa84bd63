"""Regenerate docs/profile-keys.md, the reference of every robot-profile key, from the
schema itself: ``python docs/make_profile_keys.py`` (a test fails when it is stale)."""

from __future__ import annotations

from pathlib import Path

from ballbot_analysis.profiles.reference import markdown

INTRO = """# Robot profile keys

Every key of a robot profile (`ballbot.robot/1`), generated from the schema the loader
validates against. Dimensioned values take a unit (`"25 kg"`, `"45 deg"`); the unit
column says what they are stored in. `key[]` is a list of tables (`[[source.map]]`);
sections with variants (`drive`, `odometry`) list the keys of each. See
[profiles](profiles.md) for how to write one.

"""


def text() -> str:
    return INTRO + markdown()


if __name__ == "__main__":
    (Path(__file__).parent / "profile-keys.md").write_text(text(), encoding="utf-8")
