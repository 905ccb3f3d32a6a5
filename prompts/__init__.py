"""Task prompt templates: the FAEA paper's template, adapted to direct tool use.

* ``baseline``: the core template;
* ``coaching``: baseline plus the paper's coaching tips;
* ``pilot``: baseline with the pilot study's cap of 10 tries.

Placeholders are written ``{{NAME}}``; `render` fills them and refuses to leave one unfilled.
``{{> name}}`` includes the shared part ``name.md`` (the tools section every variant has).
"""

from __future__ import annotations

import re
from importlib import resources

from faea.contract.errors import UnknownNameError

VARIANTS = ("baseline", "coaching", "pilot")
PILOT_MAX_TRIES = 10
_PLACEHOLDER = re.compile(r"\{\{([A-Z_]+)\}\}")
_INCLUDE = re.compile(r"\{\{> ([a-z_]+)\}\}")


class UnknownPromptError(UnknownNameError):
    """A prompt variant that does not exist; the message lists the variants."""


def _read(name: str) -> str:
    return resources.files(__name__).joinpath(f"{name}.md").read_text()


def template(variant: str) -> str:
    """The variant's text with its shared parts included (placeholders left as they are)."""
    if variant not in VARIANTS:
        raise UnknownPromptError(f"unknown prompt variant {variant!r}; valid variants: {', '.join(VARIANTS)}")
    return _included(_read(variant))


def _included(text: str) -> str:
    return _INCLUDE.sub(lambda m: _included(_read(m.group(1)).rstrip("\n")), text)


def skill_tier(tools: str) -> str:
    """The prompt's section on the skill tools (`faea serve --tools skills`); empty for the five primitives."""
    return _read("_skills").rstrip("\n") if tools == "skills" else ""


def render(variant: str, **values: object) -> str:
    """Fill a template; every placeholder must be given (names are upper-case in the template)."""
    text = template(variant)
    missing = sorted({name for name in _PLACEHOLDER.findall(text) if name.lower() not in values})
    if missing:
        raise ValueError(f"prompt {variant!r} needs values for: {', '.join(missing)}")
    return _PLACEHOLDER.sub(lambda m: str(values[m.group(1).lower()]), text)
