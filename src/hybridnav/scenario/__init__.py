"""Scenario files: schema, loader and builder."""

from hybridnav.scenario._build import (
    RobotGroup,
    build_group,
    build_groups,
    build_sensors,
    build_world,
    group_problems,
    robot_radius,
    start_clearance,
)
from hybridnav.scenario._errors import issues_from_validation_error
from hybridnav.scenario._load import (
    Scenario,
    as_scenario,
    load_scenario,
    is_sweep_data,
    raise_issues,
    read_yaml_file,
    robot_copy_names,
    scenario_from_dict,
    scenario_from_file_data,
)
from hybridnav.scenario._schema import DEFAULT_CPU_BUDGET, ScenarioSpec, WorldSpec
from hybridnav.scenario._yaml import load_yaml_text

__all__ = [
    "DEFAULT_CPU_BUDGET",
    "RobotGroup",
    "Scenario",
    "ScenarioSpec",
    "as_scenario",
    "build_groups",
    "group_problems",
    "build_world",
    "load_scenario",
    "robot_copy_names",
    "scenario_from_dict",
    "build_group",
    "build_sensors",
    "robot_radius",
    "start_clearance",
    "issues_from_validation_error",
    "is_sweep_data",
    "raise_issues",
    "read_yaml_file",
    "scenario_from_file_data",
    "WorldSpec",
    "load_yaml_text",
]
