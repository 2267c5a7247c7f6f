"""The thesis's base-trajectory planner (§5): the tree, the feedback rule, the criterion."""

from trax_gym.planner.params import THESIS_SIZED, PlannerParams
from trax_gym.planner.planner import BaseTrajectoryPlanner, Plan, seven_points

__all__ = ["THESIS_SIZED", "BaseTrajectoryPlanner", "Plan", "PlannerParams", "seven_points"]
