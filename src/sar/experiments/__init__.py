"""Paper experiments as recipes with budget presets, planned into phases and run here or on a cluster."""

from __future__ import annotations

from sar.errors import SarError
from sar.experiments.locomotion import LOCOMOTION
from sar.experiments.recipe import Budget, Recipe, parse_methods, plan, total_samples
from sar.experiments.reorient import REORIENT
from sar.experiments.robots import HUMANOID_RECIPE, SHADOWHAND_REORIENT, SHADOWHAND_TRANSFER

RECIPES: dict[str, Recipe] = {
    r.name: r for r in (REORIENT, LOCOMOTION, SHADOWHAND_TRANSFER, SHADOWHAND_REORIENT, HUMANOID_RECIPE)
}


def get_recipe(name: str) -> Recipe:
    """The recipe called ``name``; unknown names are refused with the list of valid ones."""
    if name not in RECIPES:
        from sar.experiments.ablations import ABLATIONS

        valid = ", ".join([*RECIPES, *ABLATIONS])
        raise SarError(f"unknown experiment {name!r}; choose one of {valid}")
    return RECIPES[name]


__all__ = ["RECIPES", "Budget", "Recipe", "get_recipe", "parse_methods", "plan", "total_samples"]
