"""Paper experiments as recipes with budget presets, planned into phases and run on this machine."""

from __future__ import annotations

from sar.experiments.locomotion import LOCOMOTION
from sar.experiments.recipe import Budget, Recipe, parse_methods, plan, total_samples
from sar.experiments.reorient import REORIENT

RECIPES: dict[str, Recipe] = {r.name: r for r in (REORIENT, LOCOMOTION)}


def get_recipe(name: str) -> Recipe:
    """The recipe called ``name``; unknown names are refused with the list of valid ones."""
    if name not in RECIPES:
        from sar.experiments.ablations import ABLATIONS

        valid = ", ".join([*RECIPES, *ABLATIONS])
        raise ValueError(f"unknown experiment {name!r}; choose one of {valid}")
    return RECIPES[name]


__all__ = ["RECIPES", "Budget", "Recipe", "get_recipe", "parse_methods", "plan", "total_samples"]
