from __future__ import annotations

import pytest

from faea.prompts import VARIANTS, UnknownPromptError, render, skill_tier, template

VALUES = {
    "task_description": "pick up the puck",
    "benchmark": "metaworld",
    "task_id": "pick-place-v3",
    "max_tries": 10,
    "skill_tier": skill_tier("primitives"),
}


@pytest.mark.parametrize("variant", VARIANTS)
def test_every_variant_renders_with_no_placeholder_left(variant):
    text = render(variant, **VALUES)
    assert "{{" not in text and "with task: pick up the puck" in text and "`pick-place-v3`" in text


def test_variants_differ_as_the_paper_describes():
    baseline, coaching, pilot = (render(v, **VALUES) for v in VARIANTS)
    assert "Coaching Tips" in coaching and "Keep a high z height" in coaching and "Coaching" not in baseline
    assert "at most 10 tries" in pilot and "at most" not in baseline and "at most" not in coaching


def test_unknown_variant_and_missing_values_are_refused():
    with pytest.raises(UnknownPromptError, match="valid variants: baseline, coaching, pilot"):
        template("fancy")
    with pytest.raises(ValueError, match="needs values for: SKILL_TIER, TASK_DESCRIPTION"):
        render("baseline", benchmark="x", task_id="y")


@pytest.mark.parametrize("variant", VARIANTS)
def test_every_variant_explains_orientation_waypoints_and_the_scene(variant):
    text = render(variant, **VALUES)
    for needle in ("`orientation`", "hand_rpy", "`waypoints`", "stalled", "geometry", "goal", "moving"):
        assert needle in text, needle


@pytest.mark.parametrize("variant", VARIANTS)
def test_the_skill_tier_is_explained_only_where_the_server_offers_it(variant):
    primitives = render(variant, **VALUES)
    skills = render(variant, **{**VALUES, "skill_tier": skill_tier("skills")})
    assert "## The skill tools" not in primitives and "`pick(object)`" not in primitives
    assert "## The skill tools" in skills and "`place(object, target, relation)`" in skills and "`reason`" in skills
